//! Write-back of editor changes into the lab file's text, keeping comments and layout.
//!
//! Adapter: `lab::edit::apply_edits` / `lab::edit::save` (owned by the lab engineer) are not in the
//! skeleton yet; this does the same with toml_edit so the editor can save today. Replace the body
//! of these two functions with calls into `lab::edit` once it lands.

use std::path::Path;

use crate::lab::LabError;

/// Splits `sphere[1].radius` into ("sphere", Some(1), "radius") and `cloth.ks` into
/// ("cloth", None, "ks").
fn split_path(path: &str) -> Option<(&str, Option<usize>, &str)> {
    let (head, key) = path.split_once('.')?;
    match head.split_once('[') {
        Some((table, idx)) => {
            let idx = idx.strip_suffix(']')?.parse().ok()?;
            Some((table, Some(idx), key))
        }
        None => Some((head, None, key)),
    }
}

fn edit_error(file: &str, field: &str, message: String) -> LabError {
    LabError {
        file: file.to_string(),
        line: 0,
        column: 0,
        field: field.to_string(),
        message,
    }
}

/// Returns `text` with each `(path, value)` set; values are TOML text. Comments, order and the
/// decoration (spacing, trailing comments) of a replaced value are kept.
pub fn apply_edits(text: &str, file: &str, edits: &[(String, String)]) -> Result<String, LabError> {
    let mut doc: toml_edit::DocumentMut = text
        .parse()
        .map_err(|e: toml_edit::TomlError| edit_error(file, "", e.to_string()))?;
    for (path, value) in edits {
        let (table, index, key) = split_path(path)
            .ok_or_else(|| edit_error(file, path, "not a field path".to_string()))?;
        let mut new: toml_edit::Value = value
            .parse()
            .map_err(|e: toml_edit::TomlError| edit_error(file, path, e.to_string()))?;
        let tbl: &mut toml_edit::Table = match index {
            None => {
                let item = doc
                    .entry(table)
                    .or_insert_with(|| toml_edit::Item::Table(toml_edit::Table::new()));
                item.as_table_mut()
                    .ok_or_else(|| edit_error(file, path, format!("[{table}] is not a table")))?
            }
            Some(i) => doc
                .get_mut(table)
                .and_then(|t| t.as_array_of_tables_mut())
                .and_then(|a| a.get_mut(i))
                .ok_or_else(|| edit_error(file, path, format!("no [[{table}]] number {i}")))?,
        };
        match tbl.get_mut(key).and_then(|it| it.as_value_mut()) {
            Some(old) => {
                *new.decor_mut() = old.decor().clone();
                *old = new;
            }
            None => {
                tbl.insert(key, toml_edit::value(new));
            }
        }
    }
    Ok(doc.to_string())
}

/// Writes the lab text atomically (temp file + rename), so the watcher never sees half a file.
pub fn save(path: &Path, text: &str) -> std::io::Result<()> {
    crate::out::atomic::write_atomic(path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "# my lab\n[cloth]\nks = 5000.0  # stiff\nnx = 20\n\n[[sphere]]\nradius = 0.2\n\n[[sphere]]\nradius = 0.3\n";

    #[test]
    fn edits_keep_comments_and_layout() {
        let out = apply_edits(
            TEXT,
            "lab.toml",
            &[
                ("cloth.ks".into(), "800.0".into()),
                ("sphere[1].radius".into(), "0.25".into()),
                ("wind.enabled".into(), "true".into()),
            ],
        )
        .unwrap();
        assert!(out.starts_with("# my lab\n[cloth]\nks = 800.0  # stiff\nnx = 20\n"));
        assert!(out.contains("radius = 0.2\n"));
        assert!(out.contains("radius = 0.25\n"));
        assert!(out.contains("[wind]\nenabled = true\n"));
    }

    #[test]
    fn bad_paths_and_values_are_errors_naming_the_field() {
        let e = apply_edits(
            TEXT,
            "lab.toml",
            &[("sphere[5].radius".into(), "1.0".into())],
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "lab.toml: sphere[5].radius: no [[sphere]] number 5"
        );
        let e = apply_edits(TEXT, "lab.toml", &[("cloth.ks".into(), "1.0.0".into())]).unwrap_err();
        assert!(e.to_string().starts_with("lab.toml: cloth.ks: "), "{e}");
    }

    #[test]
    fn save_replaces_the_file_whole() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("lab.toml");
        std::fs::write(&p, "old").unwrap();
        save(&p, TEXT).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), TEXT);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
