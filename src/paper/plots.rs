//! The report's pictures, each written as PNG and SVG into the report folder: the maze with its
//! shortest path, Q-learning curves, with/without-epsilon bars, a heat map over case x
//! (exploration, adaptive), DQN width against time and against R^2, and DQN learning curves.

use std::collections::BTreeMap;
use std::path::Path;

use super::reference as paper;
use super::tables::{DqnRow, QRow, Tables};
use crate::error::Result;
use crate::maze::{render, Maze, Overlay};
use crate::report::{BarChart, BarGroup, Chart, Heatmap, Legend, LineChart, Series};
use crate::stats::{mean, Stats};

/// One picture of the report.
#[derive(Clone, Debug)]
pub struct Picture {
    /// Which part of the report shows it: `maze`, `q` or `dqn`.
    pub section: &'static str,
    /// The caption the report prints under the picture.
    pub caption: String,
    /// The PNG file name, relative to the report folder.
    pub png: String,
    /// The SVG file name, relative to the report folder.
    pub svg: String,
}

fn save(out: &Path, stem: &str, section: &'static str, caption: &str, chart: &dyn Chart) -> Result<Picture> {
    chart.save(&out.join(stem))?;
    Ok(Picture { section, caption: caption.into(), png: format!("{stem}.png"), svg: format!("{stem}.svg") })
}

/// The x of curve window `i` (its middle episode, 1-based).
fn window_x(i: usize, every: u32) -> f64 {
    i as f64 * every as f64 + (every as f64 + 1.0) / 2.0
}

fn curve_points(curve: &[Option<f64>], every: u32) -> Vec<(f64, f64)> {
    curve.iter().enumerate().filter_map(|(i, v)| v.map(|v| (window_x(i, every), v))).collect()
}

fn mean_or_nan(s: &Option<Stats>) -> f64 {
    s.map_or(f64::NAN, |s| s.mean)
}

fn half_ci(s: &Option<Stats>) -> f64 {
    s.and_then(|s| s.ci95_half()).unwrap_or(0.0)
}

/// Mean Pearson R per width of the supervised fits (cases of equal width pooled).
fn supervised_r(fits: &[crate::fit::FitResult]) -> Vec<(f64, f64)> {
    let mut m: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
    for f in fits {
        if let Some(r) = f.pearson_r {
            m.entry(f.hidden).or_default().push(r);
        }
    }
    m.into_iter().filter_map(|(h, v)| mean(v).map(|m| (h as f64, m))).collect()
}

/// Draws every picture into `out`; returns them in report order.
pub fn draw(t: &Tables, maze: &Maze, out: &Path) -> Result<Vec<Picture>> {
    let mut pics = Vec::new();
    // The maze and its shortest path.
    let path = maze.shortest_path_cells();
    let overlay = Overlay { policy: None, path: path.as_deref() };
    let png = render::to_png(maze, Some(&overlay), 12)?;
    crate::io::write_file(&out.join("maze.png"), &png)?;
    crate::io::write_file(&out.join("maze.svg"), render::to_svg(maze, Some(&overlay)).as_bytes())?;
    pics.push(Picture {
        section: "maze",
        caption: format!(
            "The {}x{} maze: start green, goal red, the {}-step shortest path blue",
            maze.width(),
            maze.height(),
            t.maze.shortest_path.unwrap_or(0)
        ),
        png: "maze.png".into(),
        svg: "maze.svg".into(),
    });
    let cases: Vec<String> = (1..=9).map(|c| format!("case {c}")).collect();
    // Q-learning curves, epsilon-greedy, fixed alpha/gamma.
    let fixed_eps: Vec<&QRow> = (1..=9).filter_map(|c| t.q_row(c, true, false)).collect();
    if fixed_eps.iter().any(|r| r.curve.iter().any(Option::is_some)) {
        let series = fixed_eps
            .iter()
            .map(|r| {
                let i = r.case as usize - 1;
                Series::new(
                    format!("{} (a {}, g {})", r.case, paper::CASE_ALPHA[i], paper::CASE_GAMMA[i]),
                    curve_points(&r.curve, r.curve_every),
                )
            })
            .collect();
        let chart = LineChart {
            title: "Q-learning, epsilon-greedy: steps per episode".into(),
            x_label: "episode".into(),
            y_label: "steps per episode".into(),
            series,
            log_y: true,
            legend: Legend::Outside,
            ..Default::default()
        };
        pics.push(save(
            out,
            "q_curves",
            "q",
            "Q-learning curves per case (epsilon-greedy, fixed alpha/gamma)",
            &chart,
        )?);
    }
    // With and without epsilon: episodes to convergence per case.
    let bars = |eps: bool, adaptive: bool, name: &str| {
        let rows: Vec<Option<&QRow>> = (1..=9).map(|c| t.q_row(c, eps, adaptive)).collect();
        BarGroup::new(name, rows.iter().map(|r| r.map_or(f64::NAN, |r| mean_or_nan(&r.episodes))).collect())
            .with_errors(rows.iter().map(|r| r.map_or(0.0, |r| half_ci(&r.episodes))).collect())
    };
    let chart = BarChart {
        title: "Episodes to convergence, with and without epsilon-greedy (fixed alpha/gamma)".into(),
        x_label: "case".into(),
        y_label: "episodes (mean, 95% CI)".into(),
        categories: cases.clone(),
        groups: vec![bars(true, false, "epsilon-greedy"), bars(false, false, "pure greedy")],
        ..Default::default()
    };
    if let Ok(p) =
        save(out, "q_epsilon_bars", "q", "Episodes to convergence with and without epsilon-greedy", &chart)
    {
        pics.push(p);
    }
    // Heat map: case x (exploration, adaptive).
    let variants = [(true, false), (false, false), (true, true), (false, true)];
    let values: Vec<Vec<Option<f64>>> = (1..=9)
        .map(|c| {
            variants.iter().map(|&(e, a)| t.q_row(c, e, a).and_then(|r| r.episodes.map(|s| s.mean))).collect()
        })
        .collect();
    let chart = Heatmap {
        title: "Q-learning: mean episodes to convergence".into(),
        x_label: "exploration, alpha/gamma".into(),
        y_label: "case".into(),
        x_ticks: ["eps, fixed", "greedy, fixed", "eps, adaptive", "greedy, adaptive"]
            .map(String::from)
            .to_vec(),
        y_ticks: (0..9)
            .map(|i| format!("{}: a{} g{}", i + 1, paper::CASE_ALPHA[i], paper::CASE_GAMMA[i]))
            .collect(),
        values,
        annotate: Some(0),
        colorbar_label: "episodes".into(),
        ..Default::default()
    };
    if let Ok(p) = save(out, "q_heatmap", "q", "Episodes to convergence over case and variant", &chart) {
        pics.push(p);
    }
    // DQN: per width (cases of equal width pooled), sorted by width.
    let mut by_width: BTreeMap<u32, Vec<&DqnRow>> = BTreeMap::new();
    for r in &t.dqn {
        by_width.entry(r.hidden).or_default().push(r);
    }
    let pooled = |f: &dyn Fn(&DqnRow) -> Option<f64>| -> Vec<(f64, f64)> {
        by_width
            .iter()
            .filter_map(|(&h, rs)| {
                let v: Vec<f64> = rs.iter().filter_map(|r| f(r)).collect();
                (!v.is_empty()).then(|| (h as f64, v.iter().sum::<f64>() / v.len() as f64))
            })
            .collect()
    };
    let paper_by_width = |vals: &[f64; 9]| -> Vec<(f64, f64)> {
        let mut m: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
        for (i, &h) in paper::TABLE5_HIDDEN.iter().enumerate() {
            m.entry(h).or_default().push(vals[i]);
        }
        m.into_iter().filter_map(|(h, v)| mean(v).map(|m| (h as f64, m))).collect()
    };
    let ours_t = pooled(&|r| r.seconds.map(|s| s.mean));
    let mut series = vec![Series::new("paper (MATLAB), Table 5", paper_by_width(&paper::TABLE5_SECONDS))];
    if !ours_t.is_empty() {
        series.push(Series::new("mazerl RL reading: 2000 episodes", ours_t));
    }
    let mut fit_t: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
    for f in &t.supervised {
        fit_t.entry(f.hidden).or_default().push(f.seconds);
    }
    let fit_t: Vec<(f64, f64)> =
        fit_t.into_iter().map(|(h, v)| (h as f64, v.iter().sum::<f64>() / v.len() as f64)).collect();
    if !fit_t.is_empty() {
        series.push(Series::new("mazerl supervised fit: 2000 iterations", fit_t));
    }
    let chart = LineChart {
        title: "DQN: hidden width against time per network".into(),
        x_label: "neurons per hidden layer".into(),
        y_label: "seconds per network (different work per curve)".into(),
        series,
        markers: true,
        log_y: true,
        legend: Legend::Outside,
        ..Default::default()
    };
    pics.push(save(out, "dqn_time", "dqn", "Hidden width against time per network", &chart)?);
    let chart = LineChart {
        title: "DQN: hidden width against regression".into(),
        x_label: "neurons per hidden layer".into(),
        y_label: "R / R^2".into(),
        series: vec![
            Series::new("paper R (Table 5)", paper_by_width(&paper::TABLE5_REGRESSION)),
            Series::new("R, supervised fit of Q* (paper's reading)", supervised_r(&t.supervised)),
            Series::new("R vs TD targets (RL reading)", pooled(&|r| r.r_targets.map(|s| s.mean))),
            Series::new("R² vs V* (RL reading)", pooled(&|r| r.r2_vstar.map(|s| s.mean))),
        ],
        markers: true,
        // R^2 below -1 (worse than predicting the mean, by far) is cut off to keep 0..1 readable.
        y_range: Some((-1.0, 1.0)),
        legend: Legend::Outside,
        ..Default::default()
    };
    pics.push(save(
        out,
        "dqn_r2",
        "dqn",
        "Hidden width against regression quality, both readings of Table 5 (R² below -1 cut off)",
        &chart,
    )?);
    let curves: Vec<Series> = by_width
        .iter()
        .map(|(&h, rs)| {
            let mean = super::tables::mean_curve(rs.iter().map(|r| r.curve.as_slice()));
            Series::new(format!("{h} neurons"), curve_points(&mean, rs[0].curve_every))
        })
        .filter(|s| !s.points.is_empty())
        .collect();
    if !curves.is_empty() {
        let chart = LineChart {
            title: "DQN: steps per iteration".into(),
            x_label: "iteration (training episode)".into(),
            y_label: "steps per iteration".into(),
            series: curves,
            log_y: true,
            legend: Legend::Outside,
            ..Default::default()
        };
        pics.push(save(out, "dqn_curves", "dqn", "DQN learning curves per width", &chart)?);
    }
    Ok(pics)
}
