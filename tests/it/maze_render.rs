//! Rendering: terminal text, SVG and PNG, with and without overlays.

use mazerl::env::Rewards;
use mazerl::maze::render::{to_png, to_svg, to_terminal};
use mazerl::maze::{Action, Maze, Overlay, ParseOptions, SolveOptions};

fn tiny() -> Maze {
    Maze::parse("#####\n#S..#\n###.#\n#G..#\n#####\n", &ParseOptions::default()).unwrap()
}

#[test]
fn terminal_draws_one_char_per_cell() {
    let m = tiny();
    let plain = to_terminal(&m, None);
    assert_eq!(plain, "█████\n█S  █\n███ █\n█G  █\n█████\n");
    let path = m.shortest_path_cells().unwrap();
    let sol = m.value_iteration(&Rewards::default(), 0.9, &SolveOptions::default()).unwrap();
    let shown = to_terminal(&m, Some(&Overlay { policy: Some(&sol.policy), path: None }));
    assert_eq!(shown, "█████\n█S→↓█\n███↓█\n█G←←█\n█████\n");
    let shown = to_terminal(&m, Some(&Overlay { policy: None, path: Some(&path) }));
    assert_eq!(shown, "█████\n█S••█\n███•█\n█G••█\n█████\n");
}

#[test]
fn overlays_out_of_range_are_ignored() {
    let m = tiny();
    let policy = vec![Some(Action::Up); 3];
    let path = [usize::MAX, 1000, 7];
    let o = Overlay { policy: Some(&policy), path: Some(&path) };
    assert_eq!(to_terminal(&m, Some(&o)).lines().count(), 5);
    assert!(to_svg(&m, Some(&o)).ends_with("</svg>\n"));
    assert!(to_png(&m, Some(&o), 6).is_ok());
}

#[test]
fn svg_is_well_formed_enough() {
    let m = tiny();
    let path = m.shortest_path_cells().unwrap();
    let sol = m.value_iteration(&Rewards::default(), 0.9, &SolveOptions::default()).unwrap();
    for overlay in [None, Some(Overlay { policy: Some(&sol.policy), path: Some(&path) })] {
        let svg = to_svg(&m, overlay.as_ref());
        assert!(svg.starts_with("<svg "), "{svg}");
        assert!(svg.trim_end().ends_with("</svg>"));
        assert_eq!(svg.matches('<').count(), svg.matches('>').count());
        assert!(svg.contains(r#"viewBox="0 0 5 5""#));
        assert_eq!(svg.contains("<polyline"), overlay.is_some());
    }
}

fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

#[test]
fn png_decodes_with_the_right_size_and_colours() {
    let m = tiny();
    let (w, h, px) = decode(&to_png(&m, None, 8).unwrap());
    assert_eq!((w, h), (40, 40));
    let at = |x: usize, y: usize| &px[(y * 40 + x) * 3..(y * 40 + x) * 3 + 3];
    assert_eq!(at(0, 0), [0x22, 0x22, 0x22], "wall");
    assert_eq!(at(12, 12), [0x2e, 0x7d, 0x32], "start at cell (1,1)");
    assert_eq!(at(12, 28), [0xc6, 0x28, 0x28], "goal at cell (3,1)");
    let path = m.shortest_path_cells().unwrap();
    let (_, _, px) = decode(&to_png(&m, Some(&Overlay { policy: None, path: Some(&path) }), 8).unwrap());
    assert_eq!(&px[(12 * 40 + 20) * 3..(12 * 40 + 20) * 3 + 3], [0x1e, 0x63, 0xd6], "path at cell (1,2)");
    assert_eq!(decode(&to_png(&m, None, 1).unwrap()).0, 5);
}

#[test]
fn png_rejects_silly_sizes() {
    let m = tiny();
    assert!(to_png(&m, None, 0).unwrap_err().to_string().contains("invalid cell_px"));
    assert!(to_png(&m, None, u32::MAX).is_err());
}
