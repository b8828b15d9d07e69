//! Pictures of a maze: terminal text ([`to_terminal`]), SVG ([`to_svg`]) and PNG ([`to_png`]),
//! each with an optional [`Overlay`] of policy arrows and/or a path.
//!
//! Colours, the same in SVG and PNG: walls dark grey, open cells light grey, start green, goals
//! red, the path blue, policy arrows mid grey.

use std::fmt::Write as _;

use super::{Action, Cell, Maze, MazeError};

/// What to draw over the maze. Entries for out-of-range cells are ignored.
#[derive(Clone, Copy, Debug, Default)]
pub struct Overlay<'a> {
    /// An action per cell (row-major), e.g. [`super::Solution::policy`]; `None` draws nothing.
    pub policy: Option<&'a [Option<Action>]>,
    /// Cells in order, e.g. [`Maze::shortest_path_cells`].
    pub path: Option<&'a [usize]>,
}

const WALL: [u8; 3] = [0x22, 0x22, 0x22];
const OPEN: [u8; 3] = [0xf4, 0xf4, 0xf4];
const START: [u8; 3] = [0x2e, 0x7d, 0x32];
const GOAL: [u8; 3] = [0xc6, 0x28, 0x28];
const PATH: [u8; 3] = [0x1e, 0x63, 0xd6];
const ARROW: [u8; 3] = [0x70, 0x70, 0x70];

fn hex(c: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

fn on_path(maze: &Maze, overlay: Option<&Overlay>) -> Vec<bool> {
    let mut mask = vec![false; maze.len()];
    for &i in overlay.and_then(|o| o.path).unwrap_or(&[]) {
        if let Some(m) = mask.get_mut(i) {
            *m = true;
        }
    }
    mask
}

fn arrow_at(overlay: Option<&Overlay>, i: usize) -> Option<Action> {
    overlay.and_then(|o| o.policy).and_then(|p| p.get(i).copied().flatten())
}

/// One character per cell: `█` wall, space open, `S`, `G`, `•` path, `↑↓←→` policy; start and
/// goal win over the path, the path over arrows. Rows end with a newline.
pub fn to_terminal(maze: &Maze, overlay: Option<&Overlay>) -> String {
    let path = on_path(maze, overlay);
    let mut out = String::with_capacity(maze.len() * 3 + maze.height());
    for (i, &cell) in maze.cells().iter().enumerate() {
        out.push(match cell {
            Cell::Wall => '█',
            Cell::Start => 'S',
            Cell::Goal => 'G',
            Cell::Open if path[i] => '•',
            Cell::Open => match arrow_at(overlay, i) {
                Some(Action::Up) => '↑',
                Some(Action::Down) => '↓',
                Some(Action::Left) => '←',
                Some(Action::Right) => '→',
                None => ' ',
            },
        });
        if (i + 1) % maze.width() == 0 {
            out.push('\n');
        }
    }
    out
}

/// An SVG image, one unit per cell, drawn 10 pixels per cell by default viewers.
pub fn to_svg(maze: &Maze, overlay: Option<&Overlay>) -> String {
    let (w, h) = (maze.width(), maze.height());
    let mut s = String::new();
    // `write!` into a String cannot fail; the results are ignored for that reason.
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{}" viewBox="0 0 {w} {h}" shape-rendering="crispEdges">"#,
        w * 10,
        h * 10
    );
    let _ = writeln!(s, r#"<rect width="{w}" height="{h}" fill="{}"/>"#, hex(OPEN));
    // Walls as one path of horizontal runs keeps large mazes small.
    let mut d = String::new();
    for (r, row) in maze.cells().chunks(w).enumerate() {
        let mut c = 0;
        while c < w {
            if row[c] == Cell::Wall {
                let run = row[c..].iter().take_while(|&&x| x == Cell::Wall).count();
                let _ = write!(d, "M{c} {r}h{run}v1h-{run}z");
                c += run;
            } else {
                c += 1;
            }
        }
    }
    let _ = writeln!(s, r#"<path fill="{}" d="{d}"/>"#, hex(WALL));
    for (i, &cell) in maze.cells().iter().enumerate() {
        let fill = match cell {
            Cell::Start => START,
            Cell::Goal => GOAL,
            _ => continue,
        };
        let (r, c) = maze.coords(i);
        let _ = writeln!(s, r#"<rect x="{c}" y="{r}" width="1" height="1" fill="{}"/>"#, hex(fill));
    }
    if let Some(policy) = overlay.and_then(|o| o.policy) {
        let mut d = String::new();
        for (i, a) in policy.iter().enumerate().take(maze.len()) {
            let Some(a) = a else { continue };
            let (r, c) = maze.coords(i);
            let (cx, cy) = (c as f64 + 0.5, r as f64 + 0.5);
            let (dy, dx) = a.delta();
            let (dx, dy) = (dx as f64 * 0.3, dy as f64 * 0.3);
            // Shaft from behind the centre to the tip, then the two barbs back from the tip.
            let (tx, ty) = (cx + dx, cy + dy);
            let _ = write!(
                d,
                "M{:.2} {:.2}L{tx:.2} {ty:.2}M{:.2} {:.2}L{tx:.2} {ty:.2}L{:.2} {:.2}",
                cx - dx,
                cy - dy,
                tx - dx * 0.5 - dy * 0.5,
                ty - dy * 0.5 - dx * 0.5,
                tx - dx * 0.5 + dy * 0.5,
                ty - dy * 0.5 + dx * 0.5
            );
        }
        let _ = writeln!(
            s,
            r#"<path fill="none" stroke="{}" stroke-width="0.08" stroke-linecap="round" d="{d}"/>"#,
            hex(ARROW)
        );
    }
    if let Some(path) = overlay.and_then(|o| o.path) {
        let points: Vec<String> = path
            .iter()
            .filter(|&&i| i < maze.len())
            .map(|&i| {
                let (r, c) = maze.coords(i);
                format!("{}.5,{}.5", c, r)
            })
            .collect();
        let _ = writeln!(
            s,
            r#"<polyline fill="none" stroke="{}" stroke-width="0.3" stroke-linecap="round" stroke-linejoin="round" points="{}"/>"#,
            hex(PATH),
            points.join(" ")
        );
    }
    s.push_str("</svg>\n");
    s
}

/// Largest accepted PNG, in pixels (a 1001x1001 maze at 16 px per cell is 2.6e8).
const MAX_PIXELS: u64 = 1 << 28;

/// A PNG image (8-bit RGB) with `cell_px` pixels per cell side. Path cells are filled blue
/// inside a margin; policy arrows are drawn as a stick from the centre toward the next cell when
/// cells have at least 5 pixels. Errors when `cell_px` is 0 or the image would pass 2^28 pixels.
pub fn to_png(maze: &Maze, overlay: Option<&Overlay>, cell_px: u32) -> Result<Vec<u8>, MazeError> {
    let px = cell_px as u64;
    let (iw, ih) = (maze.width() as u64 * px, maze.height() as u64 * px);
    if cell_px == 0 || iw.saturating_mul(ih) > MAX_PIXELS {
        return Err(MazeError::option(
            "cell_px",
            format!("{cell_px} gives a {iw}x{ih} image; use 1 or more, and at most 2^28 pixels in all"),
        ));
    }
    let (iw, ih, px) = (iw as usize, ih as usize, px as usize);
    let path = on_path(maze, overlay);
    let mut data = vec![0u8; iw * ih * 3];
    let mut put = |x: usize, y: usize, c: [u8; 3]| {
        let o = (y * iw + x) * 3;
        if let Some(p) = data.get_mut(o..o + 3) {
            p.copy_from_slice(&c);
        }
    };
    let margin = if px >= 4 { px / 4 } else { 0 };
    for (i, &cell) in maze.cells().iter().enumerate() {
        let (r, c) = maze.coords(i);
        let (x0, y0) = (c * px, r * px);
        let base = match cell {
            Cell::Wall => WALL,
            Cell::Open => OPEN,
            Cell::Start => START,
            Cell::Goal => GOAL,
        };
        for y in 0..px {
            for x in 0..px {
                let inner = x >= margin && y >= margin && x < px - margin && y < px - margin;
                let color = if cell == Cell::Open && path[i] && inner { PATH } else { base };
                put(x0 + x, y0 + y, color);
            }
        }
        if cell == Cell::Open && px >= 5 {
            if let Some(a) = arrow_at(overlay, i) {
                let (dy, dx) = a.delta();
                let mid = px / 2;
                for t in 0..=px * 2 / 5 {
                    let x = (mid as isize + dx * t as isize) as usize;
                    let y = (mid as isize + dy * t as isize) as usize;
                    put(x0 + x, y0 + y, ARROW);
                }
            }
        }
    }
    let mut out = Vec::new();
    let encode_err = |e: png::EncodingError| MazeError::option("png", e.to_string());
    let mut encoder = png::Encoder::new(&mut out, iw as u32, ih as u32);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(encode_err)?;
    writer.write_image_data(&data).map_err(encode_err)?;
    writer.finish().map_err(encode_err)?;
    Ok(out)
}
