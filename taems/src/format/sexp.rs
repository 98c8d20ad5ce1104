//! S-expressions with positions: the syntax layer of the classic textual format.

use super::error::{ParseError, Pos};

/// Deepest nesting accepted; deeper input is rejected instead of exhausting the stack.
const MAX_DEPTH: usize = 64;

/// An atom or a parenthesised list.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Sexp {
    Atom { text: String, pos: Pos },
    List { items: Vec<Sexp>, pos: Pos },
}

impl Sexp {
    pub(crate) fn pos(&self) -> Pos {
        match self {
            Sexp::Atom { pos, .. } | Sexp::List { pos, .. } => *pos,
        }
    }
}

struct Lexer<'a> {
    file: &'a str,
    chars: std::iter::Peekable<std::str::Chars<'a>>,
    line: usize,
    column: usize,
}

impl Lexer<'_> {
    fn pos(&self) -> Pos {
        Pos { line: self.line, column: self.column }
    }

    fn bump(&mut self) -> Option<char> {
        let c = self.chars.next()?;
        if c == '\n' {
            self.line += 1;
            self.column = 1;
        } else {
            self.column += 1;
        }
        Some(c)
    }

    fn skip_space(&mut self) {
        while let Some(&c) = self.chars.peek() {
            if c == ';' {
                while self.chars.peek().is_some_and(|&c| c != '\n') {
                    self.bump();
                }
            } else if c.is_whitespace() {
                self.bump();
            } else {
                break;
            }
        }
    }

    fn err(&self, pos: Pos, msg: &str) -> ParseError {
        ParseError::new(self.file, pos, msg, None)
    }

    fn atom(&mut self) -> Result<Sexp, ParseError> {
        let pos = self.pos();
        let mut text = String::new();
        if self.chars.peek() == Some(&'"') {
            self.bump();
            loop {
                match self.bump() {
                    None => return Err(self.err(pos, "unterminated string")),
                    Some('"') => break,
                    Some('\\') => match self.bump() {
                        Some(c) => text.push(c),
                        None => return Err(self.err(pos, "unterminated string")),
                    },
                    Some(c) => text.push(c),
                }
            }
        } else {
            while let Some(&c) = self.chars.peek() {
                if c.is_whitespace() || c == '(' || c == ')' || c == ';' || c == '"' {
                    break;
                }
                text.push(c);
                self.bump();
            }
        }
        Ok(Sexp::Atom { text, pos })
    }

    fn list(&mut self, depth: usize) -> Result<Sexp, ParseError> {
        let pos = self.pos();
        if depth > MAX_DEPTH {
            return Err(self.err(pos, "nesting too deep"));
        }
        self.bump(); // '('
        let mut items = Vec::new();
        loop {
            self.skip_space();
            match self.chars.peek() {
                None => return Err(self.err(pos, "unbalanced parenthesis: `(` never closed")),
                Some(')') => {
                    self.bump();
                    return Ok(Sexp::List { items, pos });
                }
                Some('(') => items.push(self.list(depth + 1)?),
                Some(_) => items.push(self.atom()?),
            }
        }
    }
}

/// Reads every top-level s-expression of `src`.
pub(crate) fn read_all(file: &str, src: &str) -> Result<Vec<Sexp>, ParseError> {
    let mut lx = Lexer { file, chars: src.chars().peekable(), line: 1, column: 1 };
    let mut out = Vec::new();
    loop {
        lx.skip_space();
        match lx.chars.peek() {
            None => return Ok(out),
            Some('(') => out.push(lx.list(1)?),
            Some(')') => return Err(lx.err(lx.pos(), "unbalanced parenthesis: unexpected `)`")),
            Some(_) => {
                let p = lx.pos();
                return Err(lx.err(p, "expected `(` to open an object"));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_nested_lists_with_positions() {
        let v = read_all("f", "; c\n(spec_task (label \"a b\"))\n").unwrap();
        let Sexp::List { items, pos } = &v[0] else { panic!() };
        assert_eq!(*pos, Pos { line: 2, column: 1 });
        let Sexp::List { items: inner, .. } = &items[1] else { panic!() };
        assert_eq!(inner[1], Sexp::Atom { text: "a b".into(), pos: Pos { line: 2, column: 19 } });
    }

    #[test]
    fn reports_unbalanced() {
        let e = read_all("f", "(spec_task\n (label a)").unwrap_err();
        assert_eq!(e.to_string(), "f:1:1: unbalanced parenthesis: `(` never closed");
        let e = read_all("f", "(a))").unwrap_err();
        assert_eq!(e.pos, Pos { line: 1, column: 4 });
        assert!(read_all("f", &"(".repeat(1000)).is_err());
    }
}
