//! The maze text formats: every accepted spelling, the writers' round trips, and one test per
//! error kind checking that the message names the line and column.

use mazerl::maze::{detect_format, Cell, Format, Maze, MazeError, MazeErrorKind, ParseOptions};

const TINY: &str = "0 0 0 0 0\n0 2 1 1 0\n0 0 0 1 0\n0 3 1 1 0\n0 0 0 0 0\n";

fn parse(text: &str) -> Result<Maze, MazeError> {
    Maze::parse(text, &ParseOptions::default())
}

fn tiny() -> Maze {
    parse(TINY).unwrap()
}

/// Parses `text`, expecting an error of the given kind at `line:col`; returns its message.
fn error_at(text: &str, line: usize, col: usize) -> (MazeErrorKind, String) {
    let err =
        Maze::parse(text, &ParseOptions { file: Some("m.txt".into()), ..Default::default() }).unwrap_err();
    let msg = err.to_string();
    assert_eq!((err.line, err.column), (Some(line), Some(col)), "location of {msg:?}");
    assert!(
        msg.starts_with(&format!("m.txt:{line}:{col}: ")),
        "message {msg:?} should name m.txt:{line}:{col}"
    );
    (err.kind, msg)
}

#[test]
fn canonical_digits() {
    let m = tiny();
    assert_eq!((m.width(), m.height()), (5, 5));
    assert_eq!(m.start(), 6);
    assert_eq!(m.goals(), vec![16]);
    assert_eq!(m.get(2, 3), Cell::Open);
    assert_eq!(m.to_digits(), TINY);
}

#[test]
fn digit_spellings_all_read_the_same() {
    let m = tiny();
    for text in [
        "00000\n02110\n00010\n03110\n00000",
        "0,0,0,0,0\n0,2,1,1,0\n0,0,0,1,0\n0,3,1,1,0\n0,0,0,0,0\n",
        "0\t0\t0\t0\t0\n0\t2\t1\t1\t0\n0\t0\t0\t1\t0\n0\t3\t1\t1\t0\n0\t0\t0\t0\t0",
        "0 0 0 0 0; 0 2 1 1 0; 0 0 0 1 0; 0 3 1 1 0; 0 0 0 0 0",
        "[0 0 0 0 0; 0 2 1 1 0; 0 0 0 1 0; 0 3 1 1 0; 0 0 0 0 0]",
        "[0 0 0 0 0\n 0 2 1 1 0\n 0 0 0 1 0\n 0 3 1 1 0\n 0 0 0 0 0]",
        "[0 0 0 0 0;\n 0 2 1 1 0;\n 0 0 0 1 0;\n 0 3 1 1 0;\n 0 0 0 0 0;]\n",
        "maze = [0 0 0 0 0; 0 2 1 1 0; 0 0 0 1 0\n        0 3 1 1 0; 0 0 0 0 0];   % the tiny maze\n",
        "% a comment first\n\n0 0 0 0 0 % trailing comment\n0 2 1 1 0\n\n0 0 0 1 0\n0 3 1 1 0\n0 0 0 0 0\n\n",
        "0 0 0 0 0\r\n0 2 1 1 0\r\n0 0 0 1 0\r\n0 3 1 1 0\r\n0 0 0 0 0\r\n",
        "\u{feff}0 0 0 0 0\n0 2 1 1 0\n0 0 0 1 0\n0 3 1 1 0\n0 0 0 0 0\n",
        "  M_1=[00000;02110;00010;03110;00000];",
    ] {
        assert_eq!(parse(text), Ok(m.clone()), "{text:?}");
        assert_eq!(detect_format(text), Format::Digits, "{text:?}");
    }
}

#[test]
fn ascii_spellings_all_read_the_same() {
    let m = tiny();
    for text in [
        "#####\n#S..#\n###.#\n#G..#\n#####\n",
        "#####\n#S  #\n### #\n#G  #\n#####",
        "\n\n#####   \n#S..#\t\n###.#\n#G..#\r\n#####\n\n  \n",
    ] {
        assert_eq!(parse(text), Ok(m.clone()), "{text:?}");
        assert_eq!(detect_format(text), Format::Ascii);
    }
    assert_eq!(m.to_ascii(), "#####\n#S..#\n###.#\n#G..#\n#####\n");
}

#[test]
fn writers_round_trip() {
    let m = tiny();
    assert_eq!(parse(&m.to_digits()), Ok(m.clone()));
    assert_eq!(parse(&m.to_ascii()), Ok(m.clone()));
}

#[test]
fn several_goals_are_fine() {
    let m = parse("2 1 3\n3 0 3").unwrap();
    assert_eq!(m.goals(), vec![2, 3, 5]);
}

#[test]
fn ascii_without_border_needs_dots_at_row_ends() {
    let m = parse("S.\n.G").unwrap();
    assert_eq!(m.cells(), &[Cell::Start, Cell::Open, Cell::Open, Cell::Goal]);
}

#[test]
fn error_empty() {
    for text in ["", "   \n\n", "% only a comment\n", "[]", "[\n]", "maze = [];"] {
        let (kind, msg) = error_at(text, 1, 1);
        assert_eq!(kind, MazeErrorKind::Empty, "{text:?}");
        assert!(msg.contains("empty"), "{msg}");
    }
}

#[test]
fn error_ragged_digit_rows() {
    // Row 2 is one cell short: the error points just past its last cell.
    let (kind, msg) = error_at("0 0 0\n2 3\n0 0 0", 2, 4);
    assert_eq!(kind, MazeErrorKind::RaggedRow { row: 1, expected: 3, found: 2 });
    assert!(msg.contains("row 2 has 2 cells, expected 3"), "{msg}");
    // Row 3 is one too long: the error points at the extra cell.
    let (kind, _) = error_at("[0 0 0; 2 3 0; 1 1 1 1]", 1, 22);
    assert_eq!(kind, MazeErrorKind::RaggedRow { row: 2, expected: 3, found: 4 });
}

#[test]
fn error_ragged_ascii_rows() {
    let (kind, msg) = error_at("#####\n#S.G\n#####", 2, 5);
    assert_eq!(kind, MazeErrorKind::RaggedRow { row: 1, expected: 5, found: 4 });
    assert!(msg.contains("'.'"), "the message should explain trailing spaces: {msg}");
    // A blank line inside the maze is a row of no cells.
    let (kind, _) = error_at("#S#\n\n#G#", 2, 1);
    assert_eq!(kind, MazeErrorKind::RaggedRow { row: 1, expected: 3, found: 0 });
}

#[test]
fn error_unknown_character() {
    let cases: [(&str, usize, usize, char); 6] = [
        ("0 1 2\n1 4 3", 2, 3, '4'),
        ("0 1 2\n1 x 3", 2, 3, 'x'),
        ("0 1 2 é 3", 1, 7, 'é'),
        ("#S#\n#G!", 2, 3, '!'),
        ("#S#\n#\u{200b}G", 2, 2, '\u{200b}'),
        ("#S#\n#\tG", 2, 2, '\t'),
    ];
    for (text, line, col, ch) in cases {
        let (kind, msg) = error_at(text, line, col);
        assert!(
            matches!(kind, MazeErrorKind::UnknownChar { found, .. } if found == ch),
            "{text:?}: {kind:?}"
        );
        assert!(msg.contains(&format!("{ch:?}")), "{msg} should show {ch:?}");
    }
}

#[test]
fn error_syntax() {
    for (text, line, col, needle) in [
        ("[", 1, 1, "never closed"),
        ("[0 2 3\n1 1 1", 1, 1, "never closed"),
        ("0 2 3]", 1, 6, "without a matching"),
        ("[0 2 3] 1", 1, 9, "after the closing"),
        ("[0 2 [3]]", 1, 6, "unexpected '['"),
        ("maze [0 2 3]", 1, 1, "unexpected character 'm'"),
        ("x == 2", 1, 4, "unexpected character '='"),
    ] {
        let (_, msg) = error_at(text, line, col);
        assert!(msg.contains(needle), "{text:?}: {msg}");
    }
}

#[test]
fn error_no_start() {
    let (kind, msg) = error_at("\n  0 1 3\n0 1 1", 2, 3);
    assert_eq!(kind, MazeErrorKind::NoStart);
    assert!(msg.contains("no start"), "{msg}");
}

#[test]
fn error_several_starts() {
    let (kind, msg) = error_at("0 2 3\n1 1 2", 2, 5);
    assert_eq!(kind, MazeErrorKind::SeveralStarts { first: (0, 1), second: (1, 2) });
    assert!(msg.contains("row 1 col 2 and row 2 col 3"), "{msg}");
    error_at("#S#\n#GS", 2, 3);
}

#[test]
fn error_no_goal() {
    let (kind, msg) = error_at("#S.", 1, 1);
    assert_eq!(kind, MazeErrorKind::NoGoal);
    assert!(msg.contains("no goal"), "{msg}");
}

#[test]
fn error_unreachable_goal() {
    let text = "2 1 0 3\n1 1 0 1";
    let (kind, msg) = error_at(text, 1, 7);
    assert_eq!(kind, MazeErrorKind::Unreachable { goal: (0, 3) });
    assert!(msg.contains("row 1 col 4"), "{msg}");
    let m = Maze::parse(text, &ParseOptions { allow_unreachable: true, file: None }).unwrap();
    assert_eq!(m.metrics().shortest_path, None);
    // One reachable goal does not excuse an unreachable one.
    error_at("3 2 1 0 3", 1, 9);
    // Unreachable open cells are fine.
    assert!(parse("2 3 0 1").is_ok());
}

#[test]
fn error_too_large() {
    let wide = format!("2 3 {}", "1".repeat(9000));
    let (kind, msg) = error_at(&wide, 1, 8195);
    assert!(matches!(kind, MazeErrorKind::TooLarge { .. }), "{kind:?}");
    assert!(msg.contains("too large"), "{msg}");
    let tall = format!("2\n3\n{}", "1\n".repeat(9000));
    let (kind, _) = error_at(&tall, 8193, 1);
    assert!(matches!(kind, MazeErrorKind::TooLarge { .. }), "{kind:?}");
    // 4096 x 4097 passes each side's limit but not the cell limit (2^24).
    let row = "1".repeat(4096);
    let mut big = format!("2{}\n3{}\n", &row[1..], &row[1..]);
    for _ in 2..4097 {
        big.push_str(&row);
        big.push('\n');
    }
    let (kind, _) = error_at(&big, 4097, 1);
    assert!(matches!(kind, MazeErrorKind::TooLarge { width: 4096, .. }), "{kind:?}");
}

#[test]
fn load_names_the_file() {
    let dir = std::env::temp_dir().join(format!("mazerl-formats-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("tiny.txt");
    std::fs::write(&good, TINY).unwrap();
    assert_eq!(Maze::load(&good, &ParseOptions::default()), Ok(tiny()));

    let bad = dir.join("bad.txt");
    std::fs::write(&bad, "0 2 3\n0 5 1\n").unwrap();
    let err = Maze::load(&bad, &ParseOptions::default()).unwrap_err();
    assert!(err.to_string().starts_with(&format!("{}:2:3: ", bad.display())), "{err}");

    let named =
        Maze::load(&bad, &ParseOptions { file: Some("shown.txt".into()), ..Default::default() }).unwrap_err();
    assert!(named.to_string().starts_with("shown.txt:2:3: "), "{named}");

    let binary = dir.join("binary.txt");
    std::fs::write(&binary, b"0 2 3\n1 \xff 1\n").unwrap();
    let err = Maze::load(&binary, &ParseOptions::default()).unwrap_err();
    assert_eq!(err.kind, MazeErrorKind::NotText);
    assert_eq!((err.line, err.column), (Some(2), Some(3)));

    let missing = dir.join("missing.txt");
    let err = Maze::load(&missing, &ParseOptions::default()).unwrap_err();
    assert!(matches!(err.kind, MazeErrorKind::Io { .. }));
    assert!(err.to_string().contains("missing.txt"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
