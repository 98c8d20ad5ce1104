//! The two file formats (native TOML and classic textual TÆMS) and their errors.

mod draft;
mod error;
mod native;
mod sexp;
mod textual;

pub use error::{ParseError, Pos};
pub use native::{parse_toml, to_toml};
pub use textual::parse_textual;

use crate::model::Tree;

/// Parses by file extension: `.toml` is native, anything else the classic textual format.
pub fn parse_file_contents(file: &str, src: &str) -> Result<Tree, ParseError> {
    if file.ends_with(".toml") { parse_toml(file, src) } else { parse_textual(file, src) }
}
