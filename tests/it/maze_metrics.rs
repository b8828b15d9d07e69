//! Table 2 metrics and BFS distance fields, checked against values computed by hand.

use mazerl::maze::{Maze, ParseOptions};

fn parse(text: &str) -> Maze {
    Maze::parse(text, &ParseOptions { allow_unreachable: true, file: None }).unwrap()
}

#[test]
fn tiny_corridor() {
    // A 7-cell corridor inside a 5x5 frame: S at (1,1), G at (3,1).
    let m = parse("0 0 0 0 0\n0 2 1 1 0\n0 0 0 1 0\n0 3 1 1 0\n0 0 0 0 0");
    let x = m.metrics();
    assert_eq!((x.width, x.height, x.walls, x.passable), (5, 5, 18, 7));
    assert_eq!(x.wall_density, 18.0 / 25.0);
    assert_eq!(x.open_ratio, 7.0 / 25.0);
    assert_eq!(x.branching_factor, 12.0 / 7.0);
    assert_eq!(x.shortest_path, Some(6));
    assert_eq!(x.dead_ends, 2, "start and goal are the corridor's two ends, and count");
    assert_eq!(x.reachable_cells, 7);
    assert_eq!(m.shortest_path_cells(), Some(vec![6, 7, 8, 13, 18, 17, 16]));
    let d = m.distance_to_goal();
    assert_eq!(d[6], Some(6));
    assert_eq!(d[16], Some(0));
    assert_eq!(d[0], None);
}

#[test]
fn open_room() {
    // 3x3 all passable: corners have 2 neighbours, edges 3, the centre 4.
    let m = parse("2 1 1\n1 1 1\n1 1 3");
    let x = m.metrics();
    assert_eq!(x.branching_factor, (4.0 * 2.0 + 4.0 * 3.0 + 4.0) / 9.0);
    assert_eq!(x.wall_density, 0.0);
    assert_eq!(x.dead_ends, 0);
    assert_eq!(x.shortest_path, Some(4));
    // Deterministic tie-break: up, down, left, right — so down before right.
    assert_eq!(m.shortest_path_cells(), Some(vec![0, 3, 6, 7, 8]));
}

#[test]
fn nearest_of_several_goals() {
    let m = parse("3 1 2 1 1 1 3");
    assert_eq!(m.metrics().shortest_path, Some(2));
    assert_eq!(m.shortest_path_cells(), Some(vec![2, 1, 0]));
    let d: Vec<Option<u32>> = m.distance_to_goal();
    assert_eq!(d, vec![Some(0), Some(1), Some(2), Some(3), Some(2), Some(1), Some(0)]);
    assert_eq!(m.distances_from(2)[6], Some(4));
}

#[test]
fn unreachable_goal_and_pockets() {
    let m = parse("2 1 0 3\n0 0 0 1\n1 0 0 0");
    let x = m.metrics();
    assert_eq!(x.shortest_path, None);
    assert_eq!(m.shortest_path_cells(), None);
    assert_eq!(x.reachable_cells, 2);
    // (2,0) is isolated (0 neighbours, not a dead end); the goal pair are two dead ends, and so
    // are start and its neighbour.
    assert_eq!(x.dead_ends, 4);
    assert_eq!(
        m.distances_from(0),
        vec![Some(0), Some(1), None, None, None, None, None, None, None, None, None, None]
    );
    assert_eq!(m.distances_from(2), vec![None; 12], "from a wall nothing is reachable");
}

#[test]
fn json_keys_match_the_cli_contract() {
    let m = parse("2 1 3");
    let v: serde_json::Value = serde_json::to_value(m.metrics()).unwrap();
    for key in ["width", "height", "wall_density", "open_ratio", "branching_factor", "shortest_path"] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    assert_eq!(v["shortest_path"], 2);
    let none = parse("2 0 3").metrics();
    assert_eq!(serde_json::to_value(none).unwrap()["shortest_path"], serde_json::Value::Null);
}
