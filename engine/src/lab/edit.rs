//! Write-back for the TUI's editor: changes only the edited values of a lab file's text, keeping
//! every comment, key order and formatting elsewhere byte-identical (toml_edit's `DocumentMut`).

use std::io;
use std::path::Path;

use toml_edit::{DocumentMut, Item, Table};

use super::access::{parse_value, FieldPath};
use super::LabError;

/// Applies `(path, value)` edits (paths as for `--set`, values as TOML text) to lab `text` read
/// from `file`. A missing key is inserted in its table (the table is appended when missing); the
/// result must be a valid lab, or the error says why and nothing changes.
pub fn apply_edits(text: &str, file: &str, edits: &[(String, String)]) -> Result<String, LabError> {
    let whole_file = |message: String| LabError {
        file: file.to_string(),
        line: 0,
        column: 0,
        field: String::new(),
        message,
    };
    // the lab must be valid before, so an edit can never hide an earlier error
    super::parse_toml(text, file)?;
    let mut doc: DocumentMut = text
        .parse()
        .map_err(|e: toml_edit::TomlError| whole_file(e.message().to_string()))?;
    for (path, value) in edits {
        let at = |message: String| LabError {
            file: format!("--set {path}"),
            ..whole_file(message)
        };
        let p = FieldPath::parse(path).map_err(at)?;
        let mut new = parse_value(p.field, value).map_err(at)?;
        let table = p.field.table();
        let target: &mut dyn toml_edit::TableLike = match p.index {
            None => {
                if !doc.contains_key(table) {
                    doc.insert(table, Item::Table(Table::new()));
                }
                doc[table]
                    .as_table_like_mut()
                    .ok_or_else(|| at(format!("[{table}] is not a table")))?
            }
            Some(i) => {
                let list = doc.get_mut(table).and_then(|t| t.as_array_of_tables_mut());
                list.and_then(|a| a.get_mut(i))
                    .map(|t| t as &mut dyn toml_edit::TableLike)
                    .ok_or_else(|| at(format!("the file has no {}", p.shown())))?
            }
        };
        match target.get_mut(p.field.key()) {
            Some(Item::Value(old)) => {
                // keep the spacing and trailing comment around the old value
                *new.decor_mut() = old.decor().clone();
                *old = new;
            }
            _ => {
                // a parsed value carries the empty decor of its source text; the default decor
                // writes `key = value` like the rest of a hand-written lab
                new.decor_mut().clear();
                target.insert(p.field.key(), Item::Value(new));
            }
        }
    }
    let out = doc.to_string();
    super::parse_toml(&out, file)?;
    Ok(out)
}

/// Saves edited lab text atomically: readers see the old file or the new one, never half.
pub fn save(path: &Path, text: &str) -> io::Result<()> {
    crate::atomic::write_atomic(path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    const LAB: &str = "# my lab\n[cloth]  # the cloth\nks = 5000.0   # stiff enough\n\n# pins\npinned = [[0, 49], [49, 49]]\n";

    fn edit(text: &str, path: &str, value: &str) -> Result<String, LabError> {
        apply_edits(text, "t.toml", &[(path.to_string(), value.to_string())])
    }

    #[test]
    fn changes_only_the_value() {
        let out = edit(LAB, "cloth.ks", "6000.0").unwrap();
        assert_eq!(out, LAB.replace("5000.0", "6000.0"));
    }

    #[test]
    fn inserts_missing_keys_and_tables() {
        let out = edit(LAB, "cloth.damping", "0.5").unwrap();
        assert!(out.starts_with(LAB.trim_end()), "{out}");
        assert_eq!(
            super::super::parse_toml(&out, "t").unwrap().cloth.damping,
            0.5
        );
        let out = edit(LAB, "wind.enabled", "true").unwrap();
        assert!(out.starts_with(LAB), "{out}");
        assert!(super::super::parse_toml(&out, "t").unwrap().wind.enabled);
    }

    #[test]
    fn rejects_invalid_results_with_the_lab_message() {
        let e = edit(LAB, "cloth.ks", "-1").unwrap_err();
        assert_eq!(e.to_string(), "t.toml:3:6: cloth.ks: must be > 0, got -1");
        let e = edit(LAB, "cloth.kz", "1").unwrap_err();
        assert_eq!(
            e.to_string(),
            "--set cloth.kz: unknown field; did you mean `cloth.ks`?"
        );
    }

    #[test]
    fn an_inserted_key_is_written_like_a_hand_written_one() {
        let text = "# my lab\n[cloth]\nnx = 10\n";
        let out = apply_edits(
            text,
            "lab.toml",
            &[
                ("cloth.ks".to_string(), "800".to_string()),
                ("wind.enabled".to_string(), "true".to_string()),
            ],
        )
        .unwrap();
        assert!(out.starts_with("# my lab\n[cloth]\nnx = 10\n"), "{out}");
        assert!(out.contains("\nks = 800"), "{out}");
        assert!(out.contains("\nenabled = true"), "{out}");
    }
}
