//! `labs/reference.toml` is generated from the schema table and must never drift from it.
//! Regenerate with `CLOTHLAB_BLESS=1 cargo test --test it lab_reference`.

use std::path::Path;

use clothlab::lab::{self, schema, Collider, Lab, Sphere};

#[test]
fn reference_toml_is_up_to_date() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("labs/reference.toml");
    let want = schema::reference_toml();
    if std::env::var_os("CLOTHLAB_BLESS").is_some() {
        clothlab::out::atomic::write_atomic(&path, want.as_bytes()).unwrap();
    }
    let have = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        have == want,
        "labs/reference.toml is out of date; run CLOTHLAB_BLESS=1 cargo test --test it lab_reference"
    );
}

#[test]
fn reference_lists_every_field_with_its_unit() {
    let text = schema::reference_toml();
    for f in schema::fields() {
        let line = text
            .lines()
            .find(|l| {
                let l = l.trim_start_matches("# ");
                l.starts_with(&format!("{} = ", f.key())) && l.contains(f.doc)
            })
            .unwrap_or_else(|| panic!("{} missing from reference.toml", f.path));
        assert!(line.contains(&format!("# {}", f.unit)), "{line}");
    }
}

#[test]
fn reference_is_the_default_lab_plus_one_of_each_object() {
    let lab = lab::parse_toml(&schema::reference_toml(), "reference.toml").unwrap();
    let want = Lab {
        colliders: lab.colliders.clone(),
        ..Lab::default()
    };
    assert_eq!(lab, want);
    // one of each collider the registry lists, each with the defaults of an empty table
    assert_eq!(lab.colliders.len(), Collider::TABLES.len());
    for (c, &table) in lab.colliders.iter().zip(Collider::TABLES) {
        assert_eq!(c.shape().table(), table);
        let alone = lab::parse_toml(&format!("[[{table}]]"), "t").unwrap();
        assert_eq!(alone.colliders, std::slice::from_ref(c));
    }
    assert_eq!(
        lab.shapes::<Sphere>()[0],
        lab::parse_toml("[[sphere]]", "s")
            .unwrap()
            .shapes::<Sphere>()[0]
    );
}
