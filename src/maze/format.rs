//! The two text formats of a maze — the paper's digit matrix and ASCII art — their reader
//! ([`Maze::parse`], [`Maze::load`]) and writers ([`Maze::to_digits`], [`Maze::to_ascii`]).
//!
//! **Digits** (the paper's matrix, and the canonical format of `mazes/`): each digit is one cell,
//! `0` wall, `1` open, `2` start, `3` goal. Cells may be separated by spaces, tabs or commas, or
//! not at all (`0112`). Rows end at a newline or a `;`; empty rows are skipped. The whole matrix
//! may sit in one pair of MATLAB brackets, on one line or several (`[0 1 1; 1 2 3]`), after an
//! optional assignment (`maze = [ ... ];`). `%` starts a comment that runs to the end of the line.
//!
//! **ASCII**: `#` wall, `.` or space open, `S` start, `G` goal; one row per line. Trailing
//! whitespace is not part of a row (editors strip it), so an open cell at the end of a row must
//! be written `.`; rows must then be equally long, otherwise it is a ragged-row error. Blank lines
//! before the first row and after the last are skipped; ASCII has no comments (`#` is a wall).
//!
//! **Detection** ([`detect_format`]): the text is digits when its first non-whitespace character
//! is a digit, `[` or `%`, or when it opens with an assignment `name =`; anything else is ASCII.
//!
//! Errors carry the 1-based line and column of the offending character, counted in characters
//! (not bytes) after a leading byte-order mark. The reader never panics, whatever the input.

use std::collections::VecDeque;
use std::io::Read;
use std::path::Path;

use super::{Cell, Maze, MazeError, MazeErrorKind, MAX_CELLS, MAX_FILE_BYTES, MAX_SIDE};

/// The two text formats of a maze (see the module docs of `maze::format`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Format {
    /// The paper's matrix of digits: 0 wall, 1 open, 2 start, 3 goal.
    Digits,
    /// ASCII art: `#` wall, `.` or space open, `S` start, `G` goal.
    Ascii,
}

/// How [`Maze::parse`] and [`Maze::load`] read a maze.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ParseOptions {
    /// Accept goals that cannot be reached from the start (by default an error). Unreachable
    /// open cells are always accepted.
    pub allow_unreachable: bool,
    /// The file name errors should carry; [`Maze::load`] fills it from the path when `None`.
    pub file: Option<String>,
}

/// Which format `text` is in, by the rule in the module docs.
pub fn detect_format(text: &str) -> Format {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let trimmed = text.trim_start();
    match trimmed.chars().next() {
        Some(c) if c.is_ascii_digit() || c == '[' || c == '%' => Format::Digits,
        Some(c) if c.is_ascii_alphabetic() || c == '_' => {
            let rest = trimmed.trim_start_matches(|c: char| c.is_ascii_alphanumeric() || c == '_');
            if rest.trim_start_matches([' ', '\t']).starts_with('=') {
                Format::Digits
            } else {
                Format::Ascii
            }
        }
        _ => Format::Ascii,
    }
}

/// One row as read: where its first cell is in the text, and how many cells it has.
#[derive(Clone, Copy, Debug)]
struct Row {
    line: usize,
    column: usize,
    offset: usize,
    len: usize,
}

/// The cells and rows found in the text, before the maze invariants are checked.
struct Scan<'a> {
    text: &'a str,
    format: Format,
    cells: Vec<Cell>,
    rows: Vec<Row>,
}

impl Scan<'_> {
    /// 1-based `(line, column)` of cell `col` of row `row`, or of the place just after the row's
    /// last cell when the row is shorter.
    fn locate(&self, row: usize, col: usize) -> (usize, usize) {
        let Some(r) = self.rows.get(row) else {
            return (1, 1);
        };
        let rest = self.text.get(r.offset..).unwrap_or("");
        let mut seen = 0;
        let mut after = (r.line, r.column);
        for (column, ch) in (r.column..).zip(rest.chars()) {
            let is_cell = match self.format {
                Format::Digits => ch.is_ascii_digit(),
                Format::Ascii => true,
            };
            let ends_row = match self.format {
                Format::Digits => matches!(ch, '\n' | ';' | ']' | '%'),
                Format::Ascii => ch == '\n',
            };
            if ends_row || (self.format == Format::Ascii && seen == r.len) {
                break;
            }
            if is_cell {
                if seen == col {
                    return (r.line, column);
                }
                seen += 1;
                after = (r.line, column + 1);
            }
        }
        after
    }

    fn locate_index(&self, width: usize, index: usize) -> (usize, usize) {
        self.locate(index / width, index % width)
    }
}

fn syntax(message: impl Into<String>) -> MazeError {
    MazeError::new(MazeErrorKind::Syntax { message: message.into() })
}

fn too_large(width: usize, height: usize) -> MazeError {
    MazeError::new(MazeErrorKind::TooLarge { width, height })
}

/// Records cells and rows while scanning, and stops early when the size limits are passed so a
/// huge input costs no more memory than its own text.
struct Builder {
    cells: Vec<Cell>,
    rows: Vec<Row>,
    open_row: Option<Row>,
}

impl Builder {
    fn new() -> Self {
        Self { cells: Vec::new(), rows: Vec::new(), open_row: None }
    }

    fn push(&mut self, cell: Cell, line: usize, column: usize, offset: usize) -> Result<(), MazeError> {
        let row = self.open_row.get_or_insert(Row { line, column, offset, len: 0 });
        row.len += 1;
        let len = row.len;
        if len > MAX_SIDE || self.rows.len() >= MAX_SIDE || self.cells.len() >= MAX_CELLS {
            let width = self.rows.first().map_or(len, |r| r.len.max(len));
            return Err(too_large(width, self.rows.len() + 1).at(line, column));
        }
        self.cells.push(cell);
        Ok(())
    }

    fn end_row(&mut self) {
        if let Some(row) = self.open_row.take() {
            self.rows.push(row);
        }
    }
}

fn scan_digits(text: &str) -> Result<Scan<'_>, MazeError> {
    // Where the single pair of brackets stands: not yet seen, open (with its position), closed.
    enum Bracket {
        None,
        Open(usize, usize),
        Closed,
    }
    let mut b = Builder::new();
    let mut bracket = Bracket::None;
    let mut assigned = false;
    let mut offset = 0;
    for (line_index, line) in text.split('\n').enumerate() {
        let line_no = line_index + 1;
        let mut chars = line.char_indices().peekable();
        let mut column = 0;
        while let Some((i, ch)) = chars.next() {
            column += 1;
            let col0 = column;
            let at = move |e: MazeError| e.at(line_no, col0);
            match ch {
                '%' => break,
                '0'..='3' => {
                    if matches!(bracket, Bracket::Closed) {
                        return Err(at(syntax("a cell after the closing ']' (the matrix has ended)")));
                    }
                    let cell = match ch {
                        '0' => Cell::Wall,
                        '1' => Cell::Open,
                        '2' => Cell::Start,
                        _ => Cell::Goal,
                    };
                    b.push(cell, line_no, column, offset + i)?;
                }
                ' ' | '\t' | '\r' | ',' => {}
                ';' => b.end_row(),
                '[' => {
                    if !matches!(bracket, Bracket::None) || !b.cells.is_empty() {
                        return Err(at(syntax(
                            "unexpected '[' (one pair of brackets around the whole matrix is allowed)",
                        )));
                    }
                    bracket = Bracket::Open(line_no, column);
                }
                ']' => {
                    if !matches!(bracket, Bracket::Open(..)) {
                        return Err(at(syntax("']' without a matching '['")));
                    }
                    bracket = Bracket::Closed;
                    b.end_row();
                }
                c if (c.is_ascii_alphabetic() || c == '_')
                    && !assigned
                    && b.cells.is_empty()
                    && matches!(bracket, Bracket::None) =>
                {
                    // `name = ...`: skip the name, then require '='.
                    while let Some(&(_, c)) = chars.peek() {
                        if !(c.is_ascii_alphanumeric() || c == '_') {
                            break;
                        }
                        chars.next();
                        column += 1;
                    }
                    while let Some(&(_, ' ' | '\t')) = chars.peek() {
                        chars.next();
                        column += 1;
                    }
                    match chars.next() {
                        Some((_, '=')) => column += 1,
                        _ => {
                            return Err(at(syntax(
                                "expected '=' after the variable name (as in `maze = [0 1; 2 3]`)",
                            )))
                        }
                    }
                    assigned = true;
                }
                other => {
                    return Err(at(MazeError::new(MazeErrorKind::UnknownChar {
                        found: other,
                        format: Format::Digits,
                    })))
                }
            }
        }
        b.end_row();
        offset += line.len() + 1;
    }
    if let Bracket::Open(line, column) = bracket {
        return Err(syntax("this '[' is never closed (expected ']' after the last row)").at(line, column));
    }
    Ok(Scan { text, format: Format::Digits, cells: b.cells, rows: b.rows })
}

fn scan_ascii(text: &str) -> Result<Scan<'_>, MazeError> {
    let mut b = Builder::new();
    let lines: Vec<&str> = text.split('\n').map(|l| l.trim_end_matches([' ', '\t', '\r'])).collect();
    let first = lines.iter().position(|l| !l.is_empty()).unwrap_or(lines.len());
    let last = lines.iter().rposition(|l| !l.is_empty()).map_or(0, |i| i + 1);
    let mut offset = 0;
    for (line_index, line) in lines.iter().enumerate() {
        // Offsets are into the untrimmed text, so they advance by the raw line's length.
        let raw_len = text.get(offset..).and_then(|t| t.split('\n').next()).map_or(0, str::len);
        if (first..last).contains(&line_index) {
            if line.is_empty() {
                // A blank line inside the maze is a row of zero cells (a ragged-row error later).
                b.rows.push(Row { line: line_index + 1, column: 1, offset, len: 0 });
            }
            for (column, (i, ch)) in line.char_indices().enumerate() {
                let cell = match ch {
                    '#' => Cell::Wall,
                    '.' | ' ' => Cell::Open,
                    'S' => Cell::Start,
                    'G' => Cell::Goal,
                    other => {
                        return Err(MazeError::new(MazeErrorKind::UnknownChar {
                            found: other,
                            format: Format::Ascii,
                        })
                        .at(line_index + 1, column + 1))
                    }
                };
                b.push(cell, line_index + 1, column + 1, offset + i)?;
            }
            b.end_row();
        }
        offset += raw_len + 1;
    }
    Ok(Scan { text, format: Format::Ascii, cells: b.cells, rows: b.rows })
}

/// Cells reachable from `from` by moves (passable 4-neighbours), as a visited mask.
pub(crate) fn reachable_mask(maze: &Maze, from: usize) -> Vec<bool> {
    let mut seen = vec![false; maze.len()];
    let mut queue = VecDeque::new();
    if maze.cells().get(from).is_some_and(|c| c.is_passable()) {
        seen[from] = true;
        queue.push_back(from);
    }
    while let Some(i) = queue.pop_front() {
        for a in super::Action::ALL {
            if let Some(n) = maze.neighbor(i, a) {
                if !seen[n] {
                    seen[n] = true;
                    queue.push_back(n);
                }
            }
        }
    }
    seen
}

fn parse_unnamed(text: &str, opts: &ParseOptions) -> Result<Maze, MazeError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let scan = match detect_format(text) {
        Format::Digits => scan_digits(text)?,
        Format::Ascii => scan_ascii(text)?,
    };
    let Some(first) = scan.rows.first() else {
        return Err(MazeError::new(MazeErrorKind::Empty).at(1, 1));
    };
    let width = first.len;
    let height = scan.rows.len();
    if let Some(r) = scan.rows.iter().position(|r| r.len != width) {
        let found = scan.rows[r].len;
        let (line, column) = scan.locate(r, found.min(width));
        return Err(
            MazeError::new(MazeErrorKind::RaggedRow { row: r, expected: width, found }).at(line, column)
        );
    }
    if width * height > MAX_CELLS {
        let (line, column) = scan.locate(MAX_CELLS / width, 0);
        return Err(too_large(width, height).at(line, column));
    }
    let first_cell = (first.line, first.column);
    let maze = Maze::new(width, height, scan.cells.clone()).map_err(|e| {
        let (line, column) = match e.kind {
            MazeErrorKind::SeveralStarts { second, .. } => scan.locate(second.0, second.1),
            _ => first_cell,
        };
        e.at(line, column)
    })?;
    if !opts.allow_unreachable {
        let seen = reachable_mask(&maze, maze.start());
        if let Some(goal) = maze.goals().into_iter().find(|&g| !seen[g]) {
            let (line, column) = scan.locate_index(width, goal);
            return Err(
                MazeError::new(MazeErrorKind::Unreachable { goal: maze.coords(goal) }).at(line, column)
            );
        }
    }
    Ok(maze)
}

impl Maze {
    /// Reads a maze from text in either format (detected as the module docs say).
    pub fn parse(text: &str, opts: &ParseOptions) -> Result<Maze, MazeError> {
        parse_unnamed(text, opts).map_err(|mut e| {
            e.file.clone_from(&opts.file);
            e
        })
    }

    /// Reads a maze file of at most [`MAX_FILE_BYTES`]. Errors carry `opts.file`, or else the
    /// path, as their file name.
    pub fn load(path: impl AsRef<Path>, opts: &ParseOptions) -> Result<Maze, MazeError> {
        let path = path.as_ref();
        let name = opts.file.clone().unwrap_or_else(|| path.display().to_string());
        let io =
            |message: String| MazeError::new(MazeErrorKind::Io { path: path.display().to_string(), message });
        if path.as_os_str().is_empty() {
            let kind = MazeErrorKind::Io {
                path: "\"\"".into(),
                message: "the path is empty; give a maze file".into(),
            };
            return Err(MazeError::new(kind));
        }
        // One byte past the limit tells a file that is too large (or endless: /dev/zero) apart.
        let mut bytes = Vec::new();
        std::fs::File::open(path)
            .and_then(|f| f.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes))
            .map_err(|e| io(e.to_string()))?;
        if bytes.len() as u64 > MAX_FILE_BYTES {
            return Err(io(format!(
                "it holds more than {} MiB, the most a maze file may (the largest maze, {MAX_CELLS} cells, is \
                 32 MiB as digits); is it the right file?",
                MAX_FILE_BYTES >> 20
            )));
        }
        let text = String::from_utf8(bytes).map_err(|e| {
            let valid = &e.as_bytes()[..e.utf8_error().valid_up_to()];
            // The valid prefix is UTF-8 by definition, so this never falls back.
            let prefix = std::str::from_utf8(valid).unwrap_or("");
            let line = prefix.matches('\n').count() + 1;
            let column = prefix.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            let mut err = MazeError::new(MazeErrorKind::NotText).at(line, column);
            err.file = Some(name.clone());
            err
        })?;
        Maze::parse(&text, &ParseOptions { file: Some(name), ..opts.clone() })
    }

    /// The canonical digit format: one row per line, digits separated by single spaces, a final
    /// newline. `Maze::parse(&m.to_digits(), ..)` gives `m` back.
    pub fn to_digits(&self) -> String {
        let mut out = String::with_capacity(self.len() * 2);
        for row in self.cells().chunks(self.width()) {
            for (c, cell) in row.iter().enumerate() {
                if c > 0 {
                    out.push(' ');
                }
                out.push(char::from(b'0' + *cell as u8));
            }
            out.push('\n');
        }
        out
    }

    /// ASCII art with `#` wall, `.` open, `S` start, `G` goal, one row per line and a final
    /// newline (open cells are `.`, never spaces, so the text survives editors and round-trips).
    pub fn to_ascii(&self) -> String {
        let mut out = String::with_capacity(self.len() + self.height());
        for row in self.cells().chunks(self.width()) {
            out.extend(row.iter().map(|cell| match cell {
                Cell::Wall => '#',
                Cell::Open => '.',
                Cell::Start => 'S',
                Cell::Goal => 'G',
            }));
            out.push('\n');
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detects_formats() {
        assert_eq!(detect_format("0 1\n2 3"), Format::Digits);
        assert_eq!(detect_format("  [0 1; 2 3]"), Format::Digits);
        assert_eq!(detect_format("maze = [0 1; 2 3];"), Format::Digits);
        assert_eq!(detect_format("% comment\n0 1"), Format::Digits);
        assert_eq!(detect_format("#S#\n#G#"), Format::Ascii);
        assert_eq!(detect_format("SG"), Format::Ascii);
        assert_eq!(detect_format(""), Format::Ascii);
    }

    #[test]
    fn locates_cells_of_spread_rows() {
        let text = "[0 1,1 ; 1 2 3\n 0 0 0]";
        let scan = scan_digits(text).unwrap();
        assert_eq!(scan.rows.len(), 3);
        assert_eq!(scan.locate(0, 2), (1, 6));
        assert_eq!(scan.locate(1, 0), (1, 10));
        assert_eq!(scan.locate(2, 2), (2, 6));
        assert_eq!(scan.locate(2, 3), (2, 7));
    }
}
