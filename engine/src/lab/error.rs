//! Lab errors: every message names the file, line, column and field.

use std::fmt;

/// A lab that could not be read or is invalid. Displays as `file:line:column: field: message`.
#[derive(Clone, Debug, PartialEq)]
pub struct LabError {
    pub file: String,
    /// 1-based; 0 when there is no position (a file that could not be read)
    pub line: usize,
    /// 1-based
    pub column: usize,
    /// dotted path, e.g. `cloth.ks` or `sphere[1].radius`; empty for whole-file errors
    pub field: String,
    pub message: String,
}

impl fmt::Display for LabError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if self.line > 0 {
            write!(f, ":{}:{}", self.line, self.column)?;
        }
        if !self.field.is_empty() {
            write!(f, ": {}", self.field)?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for LabError {}
