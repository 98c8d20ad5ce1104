//! Every malformed file in `tests/corpus` gives a one-line `file:line:column: message`
//! error and no panic.

use taems::format::parse_file_contents;

#[test]
fn malformed_files_give_one_line_errors() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus");
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        let src = std::fs::read_to_string(&path).unwrap();
        let err = parse_file_contents(&name, &src).expect_err(&name).to_string();
        assert!(!err.contains('\n'), "{name}: multi-line error {err:?}");
        let mut parts = err.splitn(4, ':');
        assert_eq!(parts.next(), Some(name.as_str()), "{err}");
        let line: usize = parts.next().unwrap().parse().unwrap_or_else(|_| panic!("{err}"));
        let col: usize = parts.next().unwrap().parse().unwrap_or_else(|_| panic!("{err}"));
        assert!(line >= 1 && col >= 1, "{err}");
        assert!(parts.next().is_some_and(|m| m.len() > 2), "{err}");
        seen += 1;
    }
    assert!(seen >= 20, "corpus has only {seen} files");
}

#[test]
fn errors_point_at_the_offending_place() {
    let cases: &[(&str, &str, usize, &str)] = &[
        ("unknown_qaf.taems", "(spec_task_group (label root)\n (qaf q_sigmoid) (subtasks a))", 2, "unknown QAF"),
        ("dup.toml", "[[task]]\nlabel = \"r\"\nqaf = \"q_min\"\nsubtasks = [\"a\"]\n[[method]]\nlabel = \"a\"\nagent = \"x\"\n[[method]]\nlabel = \"a\"\nagent = \"x\"\n", 9, "duplicate label"),
    ];
    for (file, src, line, text) in cases {
        let e = parse_file_contents(file, src).unwrap_err();
        assert_eq!(e.pos.line, *line, "{e}");
        assert!(e.message.contains(text), "{e}");
    }
    let e = parse_file_contents("c.taems", "(spec_task_group (label root) (qaf q_min) (subtasks a b))\n(spec_method (label a) (agent x) (outcomes (o (density 1))))\n(spec_method (label b) (agent x) (outcomes (o (density 1))))\n(spec_enables (label e1) (from a) (to b))\n(spec_enables (label e2) (from b) (to a))\n").unwrap_err();
    assert!(e.message.contains("cycle of enables"), "{e}");
    assert!(e.node.is_some());
}

#[test]
fn truncations_of_a_good_file_never_panic() {
    for src in [include_str!("../examples/paper_section4.taems"), include_str!("../examples/paper_section4.toml")] {
        let file = if src.starts_with(';') { "p.taems" } else { "p.toml" };
        let mut cut = 0;
        while cut < src.len() {
            if src.is_char_boundary(cut) {
                let _ = parse_file_contents(file, &src[..cut]);
            }
            cut += 97;
        }
    }
}
