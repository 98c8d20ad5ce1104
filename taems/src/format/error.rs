//! Errors of both parsers: one line, `file:line:column: message (node)`.

/// A 1-based line and column in a source file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Pos {
    /// Line, from 1.
    pub line: usize,
    /// Column (characters), from 1.
    pub column: usize,
}

impl Pos {
    /// Position of byte `offset` in `src`.
    pub fn of_offset(src: &str, offset: usize) -> Pos {
        LineIndex::new(src).pos(offset)
    }
}

/// Line starts of a source, for many positions in one file (each a binary search,
/// not a scan from the top).
#[derive(Debug, Clone)]
pub struct LineIndex<'a> {
    src: &'a str,
    starts: Vec<usize>,
}

impl<'a> LineIndex<'a> {
    /// Indexes `src`.
    pub fn new(src: &'a str) -> Self {
        let starts = std::iter::once(0).chain(src.match_indices('\n').map(|(i, _)| i + 1)).collect();
        LineIndex { src, starts }
    }

    /// Position of byte `offset` (past the end: the end).
    pub fn pos(&self, offset: usize) -> Pos {
        let offset = floor_char_boundary(self.src, offset.min(self.src.len()));
        let line = self.starts.partition_point(|&s| s <= offset);
        let column = self.src[self.starts[line - 1]..offset].chars().count() + 1;
        Pos { line, column }
    }
}

fn floor_char_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// A parse or validation error with its location.
#[derive(Debug, Clone, PartialEq)]
pub struct ParseError {
    /// File name as given by the caller.
    pub file: String,
    /// Where.
    pub pos: Pos,
    /// What is wrong (one line).
    pub message: String,
    /// Label of the offending node, when known.
    pub node: Option<String>,
}

impl std::fmt::Display for ParseError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}:{}: {}", self.file, self.pos.line, self.pos.column, self.message)?;
        if let Some(n) = &self.node {
            write!(f, " ({n})")?;
        }
        Ok(())
    }
}

impl std::error::Error for ParseError {}

impl ParseError {
    /// Builds an error; newlines in the message are flattened so it stays one line.
    pub fn new(file: &str, pos: Pos, message: impl Into<String>, node: Option<&str>) -> Self {
        let message: String = message.into();
        Self {
            file: file.to_string(),
            pos,
            message: message.split_whitespace().collect::<Vec<_>>().join(" "),
            node: node.map(str::to_string),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_to_line_and_column() {
        let src = "ab\ncdé\nf";
        assert_eq!(Pos::of_offset(src, 0), Pos { line: 1, column: 1 });
        assert_eq!(Pos::of_offset(src, 4), Pos { line: 2, column: 2 });
        assert_eq!(Pos::of_offset(src, 8), Pos { line: 3, column: 1 });
        assert_eq!(Pos::of_offset(src, 999), Pos { line: 3, column: 2 });
        let index = LineIndex::new(src);
        // Inside the two-byte é: its start.
        assert_eq!(index.pos(6), Pos { line: 2, column: 3 });
        assert_eq!(index.pos(7), Pos { line: 2, column: 4 });
        assert_eq!(index.pos(3), Pos { line: 2, column: 1 });
    }

    #[test]
    fn display_is_one_line() {
        let e = ParseError::new("m.toml", Pos { line: 3, column: 7 }, "bad\nthing", Some("t1"));
        assert_eq!(e.to_string(), "m.toml:3:7: bad thing (t1)");
    }
}
