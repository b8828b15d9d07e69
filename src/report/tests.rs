//! Charts end to end: PNG and SVG of every chart type, degenerate inputs, errors, and a gallery
//! of example charts (also written to `MAZERL_PLOT_DIR` when that is set, for a look).

use std::path::PathBuf;

use plotters::style::RGBColor;

use super::style::{LEGEND_BORDER, MISSING, PALETTE};
use super::*;
use crate::Error;

fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().expect("PNG header");
    let mut buf = vec![0; reader.output_buffer_size().expect("buffer size")];
    let info = reader.next_frame(&mut buf).expect("PNG data");
    buf.truncate(info.buffer_size());
    assert_eq!(info.color_type, png::ColorType::Rgb);
    (info.width, info.height, buf)
}

/// Pixels of exactly colour `c`.
fn count(px: &[u8], c: RGBColor) -> usize {
    px.chunks_exact(3).filter(|p| p[0] == c.0 && p[1] == c.1 && p[2] == c.2).count()
}

/// `#RRGGBB`, as plotters writes colours into SVG.
fn hex(c: RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

/// A small well-formedness check: every tag is closed in order, attribute values and text carry
/// no raw `<` or stray `&`. Returns the element names in document order.
fn check_xml(svg: &str) -> Vec<String> {
    let svg = svg.trim_start();
    assert!(svg.starts_with("<svg"), "starts with {:?}", &svg[..svg.len().min(20)]);
    let mut stack: Vec<String> = Vec::new();
    let mut names = Vec::new();
    let mut rest = svg;
    while let Some(open) = rest.find('<') {
        check_text(&rest[..open]);
        let close = rest[open..].find('>').expect("unclosed tag") + open;
        let tag = &rest[open + 1..close];
        assert!(!tag.contains('<'), "'<' inside tag {tag:?}");
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(stack.pop().as_deref(), Some(name.trim()), "mismatched </{name}>");
        } else {
            let name = tag.split(|c: char| c.is_whitespace() || c == '/').next().unwrap().to_string();
            assert_eq!(tag.matches('"').count() % 2, 0, "unbalanced quotes in {tag:?}");
            check_text(tag);
            names.push(name.clone());
            if !tag.ends_with('/') {
                stack.push(name);
            }
        }
        rest = &rest[close + 1..];
    }
    check_text(rest);
    assert!(stack.is_empty(), "unclosed: {stack:?}");
    names
}

fn check_text(t: &str) {
    for (i, _) in t.match_indices('&') {
        let ent = &t[i..];
        assert!(
            ["&amp;", "&lt;", "&gt;", "&quot;", "&apos;"].iter().any(|e| ent.starts_with(e)),
            "raw '&' in {t:?}"
        );
    }
}

/// The text of every `<text>` element (plotters writes it on a line of its own).
fn texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| Some(t[t.find('>')? + 1..t.find("</text>")?].trim().to_string()))
        .collect()
}

fn has_text(svg: &str, text: &str) -> bool {
    texts(svg).iter().any(|t| t == text)
}

/// Checks both outputs of `chart`, `size` pixels, and returns the decoded pixels and the SVG.
fn render(chart: &dyn Chart, (w, h): (u32, u32)) -> (Vec<u8>, String) {
    let (pw, ph, px) = decode(&chart.to_png().expect("png"));
    assert_eq!((pw, ph), (w, h));
    assert!(px.iter().any(|&v| v != 255), "PNG is all white");
    let svg = chart.to_svg().expect("svg");
    check_xml(&svg);
    assert!(svg.contains(&format!("viewBox=\"0 0 {w} {h}\"")));
    (px, svg)
}

const SIZE: (u32, u32) = (DEFAULT_WIDTH, DEFAULT_HEIGHT);

/// Deterministic noise in -1..1 (a small LCG), so test data and gallery are reproducible.
fn noise(state: &mut u64) -> f64 {
    *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    ((*state >> 33) as f64 / (1u64 << 31) as f64) * 2.0 - 1.0
}

fn learning_curves() -> LineChart {
    let mut rng = 7u64;
    let series = [("Q-learning", 900.0, 0.03), ("SARSA", 1100.0, 0.02), ("DQN (64 neurons)", 700.0, 0.05)]
        .into_iter()
        .map(|(name, start, rate)| {
            let pts: Vec<(f64, f64)> = (1..=300)
                .map(|e| {
                    let e = e as f64;
                    (e, 40.0 + start * (-rate * e).exp() * (1.0 + 0.15 * noise(&mut rng)))
                })
                .collect();
            let band = pts.iter().map(|&(_, y)| (y - 0.1 * y - 5.0, y + 0.1 * y + 5.0)).collect();
            Series::new(name, pts).with_band(band)
        })
        .collect();
    LineChart {
        title: "Learning curves, case 3 (mean of 20 seeds, 95% CI)".into(),
        x_label: "episode".into(),
        y_label: "steps per episode".into(),
        series,
        ..Default::default()
    }
}

fn bars() -> BarChart {
    let categories = (1..=9).map(|c| format!("case {c}")).collect();
    let greedy = vec![120.0, 85.0, 240.0, 60.0, 300.0, 150.0, 95.0, 410.0, 75.0];
    let eps = vec![100.0, 90.0, 180.0, 55.0, 210.0, 140.0, 80.0, 260.0, 70.0];
    BarChart {
        title: "Steps to converge, with and without epsilon".into(),
        x_label: "maze".into(),
        y_label: "episodes".into(),
        categories,
        groups: vec![
            BarGroup::new("greedy", greedy.clone()).with_errors(greedy.iter().map(|v| v * 0.1).collect()),
            BarGroup::new("epsilon-greedy", eps.clone()).with_errors(eps.iter().map(|v| v * 0.08).collect()),
        ],
        legend: Legend::Auto,
        ..Default::default()
    }
}

fn heatmap() -> Heatmap {
    let alphas = [0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9];
    let gammas = [0.5, 0.7, 0.8, 0.9, 0.95, 0.99];
    let values = gammas
        .iter()
        .map(|&g| {
            alphas
                .iter()
                .map(|&a| if a == 0.9 && g == 0.5 { None } else { Some((1.0 - (a - 0.3f64).abs()) * g) })
                .collect()
        })
        .collect();
    Heatmap {
        title: "Convergence rate over α × γ".into(),
        x_label: "learning rate α".into(),
        y_label: "discount γ".into(),
        x_ticks: alphas.iter().map(|a| a.to_string()).collect(),
        y_ticks: gammas.iter().map(|g| g.to_string()).collect(),
        values,
        annotate: Some(2),
        colorbar_label: "fraction converged".into(),
        ..Default::default()
    }
}

fn scatter() -> ScatterChart {
    let widths = [8.0, 16.0, 32.0, 64.0, 128.0, 256.0];
    let r2 = [0.42, 0.61, 0.77, 0.88, 0.93, 0.95];
    ScatterChart {
        title: "DQN width against R²".into(),
        x_label: "hidden width".into(),
        y_label: "R²".into(),
        series: vec![ScatterSeries::new("mean of 5 seeds", widths.iter().copied().zip(r2).collect())
            .with_labels(widths.iter().map(|w| format!("w={w}")).collect())],
        log_x: true,
        y_range: Some((0.0, 1.0)),
        legend: Legend::BottomRight,
        ..Default::default()
    }
}

#[test]
fn line_chart_shows_every_series_band_and_name() {
    let chart = learning_curves();
    let (px, svg) = render(&chart, SIZE);
    for (i, c) in PALETTE.iter().take(3).enumerate() {
        assert!(count(&px, *c) > 300, "series {i} colour {c:?}: {} pixels", count(&px, *c));
        // The line and its legend swatch.
        let strokes = svg.matches(&format!("stroke=\"{}\"", hex(*c))).count();
        assert_eq!(strokes, 2, "series {i}");
    }
    assert_eq!(svg.matches("<polygon").count(), 3, "one band per series");
    for text in ["Learning curves, case 3 (mean of 20 seeds, 95% CI)", "episode", "steps per episode"] {
        assert!(has_text(&svg, text), "{text}");
    }
    for name in ["Q-learning", "SARSA", "DQN (64 neurons)"] {
        assert!(has_text(&svg, name), "legend entry {name}");
    }
    // Tick labels on 1-2-5 steps.
    assert!(has_text(&svg, "300") && has_text(&svg, "100"), "x ticks");
}

#[test]
fn text_is_drawn_with_the_embedded_font_only() {
    let svg = learning_curves().to_svg().unwrap();
    // Text names a generic family, so a viewer without DejaVu substitutes its own sans-serif.
    assert!(svg.contains("font-family=\"sans-serif\""));
    assert!(!svg.contains("font-family=\"serif\""));
}

#[test]
fn log_axis_has_decade_ticks() {
    let chart = LineChart {
        title: "log".into(),
        series: vec![Series::new("s", (1..=1000).map(|e| (e as f64, 2000.0 / e as f64)).collect())],
        log_y: true,
        ..Default::default()
    };
    let (_, svg) = render(&chart, SIZE);
    for tick in ["1", "10", "100", "1000", "10k"] {
        assert!(has_text(&svg, tick), "{tick}: {:?}", texts(&svg));
    }
}

#[test]
fn svg_escapes_text() {
    let mut chart = learning_curves();
    chart.title = "Q & A <b> \"quoted\" 'single'".into();
    chart.series[0].name = "a<b&c".into();
    let (_, svg) = render(&chart, SIZE);
    assert!(svg.contains("Q &amp; A &lt;b&gt; &quot;quoted&quot; &apos;single&apos;"));
    assert!(svg.contains("a&lt;b&amp;c"));
    assert!(!svg.contains("<b>"));
}

#[test]
fn png_title_has_ink() {
    let (px, _) = render(&learning_curves(), SIZE);
    // The title's capitals fill rows 12..24; dark text pixels near the middle of the canvas.
    let dark = (12..24)
        .flat_map(|y| (200..600).map(move |x| (y * 800 + x) * 3))
        .filter(|&i| px[i] < 80 && px[i + 1] < 80 && px[i + 2] < 80)
        .count();
    assert!(dark > 200, "{dark} dark pixels in the title band");
    // Anti-aliased: the text's edges are greys between ink and white.
    let grey = (12..24)
        .flat_map(|y| (200..600).map(move |x| (y * 800 + x) * 3))
        .filter(|&i| px[i] > 90 && px[i] < 220 && px[i] == px[i + 1] && px[i] == px[i + 2])
        .count();
    assert!(grey > 100, "{grey} grey pixels in the title band");
}

#[test]
fn fixed_range_cuts_lines_at_the_plot_edge() {
    let chart = LineChart {
        title: "R²".into(),
        x_label: "width".into(),
        series: vec![Series::new("r2", vec![(1.0, 0.5), (2.0, -50.0), (3.0, 0.9)])],
        y_range: Some((-1.0, 1.0)),
        legend: Legend::Hidden,
        ..Default::default()
    };
    let (px, _) = render(&chart, SIZE);
    let blue = |y: usize| (0..800).any(|x| px[(y * 800 + x) * 3..][..3] == [0x00, 0x72, 0xB2]);
    assert!((0..440).any(blue), "the line is drawn");
    // Below the plot are the tick labels and the axis title: no line there.
    assert!(!(450..500).any(blue), "the line runs past the plot");
}

#[test]
fn bar_chart_draws_each_group() {
    let chart = bars();
    let (px, svg) = render(&chart, SIZE);
    assert!(count(&px, PALETTE[0]) > 2000 && count(&px, PALETTE[1]) > 2000);
    assert!(has_text(&svg, "case 9"));
    assert!(has_text(&svg, "greedy") && has_text(&svg, "epsilon-greedy"));
    // Negative values put a zero line inside the plot.
    let mut neg = bars();
    neg.groups[1].values[2] = -150.0;
    let (px, _) = render(&neg, SIZE);
    assert!(count(&px, PALETTE[1]) > 2000);
}

#[test]
fn bar_chart_skips_nan_bars_and_knows_when_empty() {
    let mut chart = bars();
    let full = count(&render(&chart, SIZE).0, PALETTE[0]);
    chart.groups[0].values[7] = f64::NAN;
    assert!(!chart.is_empty());
    let fewer = count(&render(&chart, SIZE).0, PALETTE[0]);
    assert!(fewer < full, "the NaN bar is left out ({fewer} against {full} pixels)");
    for g in &mut chart.groups {
        g.values.iter_mut().for_each(|v| *v = f64::NAN);
    }
    assert!(chart.is_empty());
    assert!(matches!(chart.to_png(), Err(Error::Invalid { .. })));
}

/// Leftmost x of the legend box's border: a run of 40 or more border-grey pixels in a row.
fn legend_left(chart: &dyn Chart) -> usize {
    let (w, _, px) = decode(&chart.to_png().unwrap());
    let w = w as usize;
    let mut best = usize::MAX;
    for row in px.chunks_exact(w * 3) {
        let mut run = 0;
        for (x, p) in row.chunks_exact(3).enumerate() {
            run = if p == [LEGEND_BORDER.0, LEGEND_BORDER.1, LEGEND_BORDER.2] { run + 1 } else { 0 };
            if run == 40 {
                best = best.min(x + 1 - 40);
            }
        }
    }
    assert_ne!(best, usize::MAX, "no legend drawn");
    best
}

#[test]
fn auto_legend_avoids_the_data() {
    let rising = |legend| LineChart {
        series: vec![Series::new("rising", (0..50).map(|i| (i as f64, i as f64)).collect())],
        legend,
        ..Default::default()
    };
    assert!(legend_left(&rising(Legend::TopRight)) > 400);
    assert!(legend_left(&rising(Legend::Auto)) < 400, "top left is free, top right is not");
    // The tall bar of case 8 sits under the top-right corner.
    assert!(legend_left(&bars()) < 400);
    let mut tr = bars();
    tr.legend = Legend::TopRight;
    assert!(legend_left(&tr) > 400);
    // Outside: right of the plot, and the plot shrinks to make room.
    let mut out = learning_curves();
    out.legend = Legend::Outside;
    assert!(legend_left(&out) > 560);
    let (_, hidden) = render(&LineChart { legend: Legend::Hidden, ..learning_curves() }, SIZE);
    assert!(!has_text(&hidden, "SARSA"));
}

/// Ten learning curves named as `sweep summary` names configurations.
fn sweep_curves() -> LineChart {
    let series = (0..10)
        .map(|i| {
            let name = format!(
                "case {}, no_epsilon={}, adaptive_alpha={}",
                i / 4 + 1,
                i % 2 == 1,
                ["null", "0.1"][i / 2 % 2]
            );
            Series::new(name, (1..=100).map(|e| (e as f64 * 10.0, 3000.0 / (e as f64 + i as f64))).collect())
        })
        .collect();
    LineChart {
        title: "paper-q: steps per episode (first 10 of 36 configs)".into(),
        x_label: "episode".into(),
        y_label: "steps per episode (mean over repeats)".into(),
        series,
        log_y: true,
        legend: Legend::Outside,
        ..Default::default()
    }
}

#[test]
fn long_legend_names_wrap_instead_of_losing_their_end() {
    let (_, svg) = render(&sweep_curves(), SIZE);
    // The settings that tell the curves apart come last: they must be in the legend.
    assert!(has_text(&svg, "case 1, no_epsilon=false,"), "{:?}", texts(&svg));
    assert!(has_text(&svg, "adaptive_alpha=0.1") && has_text(&svg, "adaptive_alpha=null"));
    assert!(!texts(&svg).iter().any(|t| t.contains("more")), "all ten fit");
}

#[test]
fn heatmap_uses_the_colour_map_and_marks_missing_cells() {
    let chart = heatmap();
    let (px, svg) = render(&chart, SIZE);
    // The smallest value gets the map's first colour, the largest its last.
    assert!(count(&px, RGBColor(0x44, 0x01, 0x54)) > 500);
    assert!(count(&px, RGBColor(0xfd, 0xe7, 0x25)) > 500);
    assert!(count(&px, MISSING) > 500, "missing cell");
    assert!(has_text(&svg, "–"));
    assert!(has_text(&svg, "0.99"), "annotation with two decimals");
    for text in ["fraction converged", "learning rate α", "discount γ", "0.95"] {
        assert!(has_text(&svg, text), "{text}");
    }
    // 42 cells and the colour bar's strips.
    assert!(svg.matches("<rect").count() >= 42 + 64);
}

#[test]
fn heatmap_fixed_range_sets_the_colour_ends() {
    let chart = Heatmap {
        title: "rate".into(),
        values: vec![vec![Some(0.5), Some(0.5)]],
        range: Some((0.0, 1.0)),
        annotate: Some(2),
        ..Default::default()
    };
    let (px, svg) = render(&chart, SIZE);
    // Both cells mid-map, the colour bar's ends labelled with the range, not the data.
    assert!(count(&px, super::style::viridis(0.5)) > 10_000);
    assert!(has_text(&svg, "0.00") && has_text(&svg, "1.00"));
}

#[test]
fn scatter_draws_markers_and_labels() {
    let (px, svg) = render(&scatter(), SIZE);
    assert!(count(&px, PALETTE[0]) > 6 * 20);
    assert_eq!(svg.matches("<circle").count(), 6 + 1, "six points and the legend's marker");
    assert!(has_text(&svg, "w=256"));
}

#[test]
fn degenerate_inputs_still_draw() {
    let nan = f64::NAN;
    let inf = f64::INFINITY;
    let long = "a very long label that keeps going ".repeat(20);
    // What the case is, the chart, and the size it has.
    type Case = (&'static str, Box<dyn Chart>, (u32, u32));
    let charts: Vec<Case> = vec![
        (
            "empty series beside a real one",
            Box::new(LineChart {
                series: vec![Series::new("empty", vec![]), Series::new("one", vec![(1.0, 2.0), (2.0, 3.0)])],
                ..Default::default()
            }),
            SIZE,
        ),
        (
            "single point",
            Box::new(LineChart { series: vec![Series::new("p", vec![(5.0, 5.0)])], ..Default::default() }),
            SIZE,
        ),
        (
            "all-equal y",
            Box::new(LineChart {
                series: vec![Series::new("flat", (0..10).map(|i| (i as f64, 3.0)).collect())],
                ..Default::default()
            }),
            SIZE,
        ),
        (
            "all zero",
            Box::new(LineChart {
                series: vec![Series::new("z", vec![(0.0, 0.0), (0.0, 0.0)])],
                ..Default::default()
            }),
            SIZE,
        ),
        (
            "NaN and inf skipped",
            Box::new(LineChart {
                series: vec![Series::new(
                    "gappy",
                    vec![(0.0, 1.0), (1.0, nan), (2.0, 2.0), (inf, 3.0), (4.0, 1.0), (5.0, -inf), (6.0, 2.0)],
                )
                .with_band(vec![
                    (0.5, 1.5),
                    (nan, nan),
                    (1.0, 3.0),
                    (0.0, 1.0),
                    (0.0, 2.0),
                    (nan, 1.0),
                    (1.0, 3.0),
                ])],
                markers: true,
                ..Default::default()
            }),
            SIZE,
        ),
        (
            "long labels",
            Box::new(LineChart {
                title: long.clone(),
                x_label: long.clone(),
                y_label: long.clone(),
                series: (0..12)
                    .map(|i| Series::new(format!("{i} {long}"), vec![(0.0, i as f64), (1.0, 1.0)]))
                    .collect(),
                ..Default::default()
            }),
            SIZE,
        ),
        (
            "negative, log x with non-positive x, fixed y cutting data",
            Box::new(LineChart {
                series: vec![Series::new(
                    "neg",
                    vec![(-1.0, -5.0), (0.0, -4.0), (1.0, -3.0), (10.0, -80.0), (100.0, 40.0)],
                )],
                log_x: true,
                y_range: Some((-10.0, 0.0)),
                legend: Legend::Outside,
                ..Default::default()
            }),
            SIZE,
        ),
        (
            "huge and tiny values",
            Box::new(LineChart {
                series: vec![Series::new("big", vec![(1e-9, 1e250), (2e-9, -1e250), (3e-9, 1e-300)])],
                ..Default::default()
            }),
            SIZE,
        ),
        (
            "bars with NaN, negatives and long categories",
            Box::new(BarChart {
                categories: vec![long.clone(), "b".into(), "c".into()],
                groups: vec![
                    BarGroup::new(long.clone(), vec![nan, -3.0, 2.0]).with_errors(vec![1.0, nan, -0.5]),
                    BarGroup::new("", vec![1.0, inf, 0.0]),
                ],
                legend: Legend::Outside,
                ..Default::default()
            }),
            SIZE,
        ),
        (
            "single-cell heatmap with equal values",
            Box::new(Heatmap { values: vec![vec![Some(0.3)]], annotate: Some(3), ..Default::default() }),
            SIZE,
        ),
        (
            "heatmap with NaN and long ticks",
            Box::new(Heatmap {
                values: vec![vec![Some(nan), Some(1.0)], vec![None, Some(-2.0)]],
                x_ticks: vec![long.clone(), "x".into()],
                y_ticks: vec![long.clone(), "y".into()],
                colorbar_label: long.clone(),
                ..Default::default()
            }),
            SIZE,
        ),
        (
            "many-cell heatmap, annotations that do not fit",
            Box::new(Heatmap {
                values: (0..60).map(|r| (0..90).map(|k| Some((r * k) as f64)).collect()).collect(),
                annotate: Some(4),
                ..Default::default()
            }),
            SIZE,
        ),
        (
            "scatter, one point, small canvas",
            Box::new(ScatterChart {
                series: vec![ScatterSeries::new("s", vec![(1.0, 1.0)]).with_labels(vec![long.clone()])],
                width: 200,
                height: 150,
                ..Default::default()
            }),
            (200, 150),
        ),
    ];
    for (what, chart, (w, h)) in charts {
        let png = chart.to_png().unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_eq!(decode(&png).0, w, "{what}");
        assert_eq!(decode(&png).1, h, "{what}");
        check_xml(&chart.to_svg().unwrap_or_else(|e| panic!("{what}: {e}")));
    }
}

#[test]
fn charts_without_data_name_themselves() {
    let nan_only = Series::new("nan", vec![(f64::NAN, 1.0), (2.0, f64::INFINITY)]);
    let cases: Vec<(Box<dyn Chart>, &str)> = vec![
        (Box::new(LineChart { title: "no series".into(), ..Default::default() }), "no series"),
        (
            Box::new(LineChart {
                title: "empty series".into(),
                series: vec![Series::new("a", vec![]), Series::new("b", vec![])],
                ..Default::default()
            }),
            "empty series",
        ),
        (
            Box::new(LineChart { title: "only nan".into(), series: vec![nan_only], ..Default::default() }),
            "only nan",
        ),
        (
            Box::new(LineChart {
                title: "log of negatives".into(),
                series: vec![Series::new("neg", vec![(-1.0, 1.0), (0.0, 2.0)])],
                log_x: true,
                ..Default::default()
            }),
            "log of negatives",
        ),
        (Box::new(BarChart { title: "no bars".into(), ..Default::default() }), "no bars"),
        (
            Box::new(Heatmap { title: "blank".into(), values: vec![vec![None, None]], ..Default::default() }),
            "blank",
        ),
        (Box::new(Heatmap::default()), "untitled heatmap"),
        (Box::new(ScatterChart::default()), "untitled scatter chart"),
    ];
    for (chart, name) in cases {
        for err in [chart.to_svg().unwrap_err(), chart.to_png().unwrap_err()] {
            match &err {
                Error::Invalid { what: n, .. } => assert!(n.contains(name), "{err}"),
                other => panic!("expected Invalid for {name}, got {other}"),
            }
        }
    }
}

#[test]
fn nonsense_sizes_are_errors() {
    for (w, h) in [(0, 500), (800, 0), (0, 0), (10, 10), (199, 500), (800, 100_000), (u32::MAX, u32::MAX)] {
        let charts: Vec<Box<dyn Chart>> = vec![
            Box::new(LineChart { width: w, height: h, ..learning_curves() }),
            Box::new(BarChart { width: w, height: h, ..bars() }),
            Box::new(Heatmap { width: w, height: h, ..heatmap() }),
            Box::new(ScatterChart { width: w, height: h, ..scatter() }),
        ];
        for chart in charts {
            let err = chart.to_png().unwrap_err();
            assert!(matches!(err, Error::Invalid { .. }), "{w}x{h}: {err}");
            assert!(err.to_string().contains(&format!("{w}x{h} pixels")), "{err}");
        }
    }
}

#[test]
fn bad_chart_data_is_an_error() {
    let mut band = learning_curves();
    band.series[0].band.pop();
    let mut range = learning_curves();
    range.y_range = Some((1.0, 1.0));
    let mut log_range = learning_curves();
    log_range.log_y = true;
    log_range.y_range = Some((0.0, 10.0));
    let mut nan_range = learning_curves();
    nan_range.x_range = Some((f64::NAN, 10.0));
    let mut ragged = heatmap();
    ragged.values[2].pop();
    let mut ticks = heatmap();
    ticks.x_ticks.pop();
    let mut heat_range = heatmap();
    heat_range.range = Some((1.0, 0.0));
    let mut bar_len = bars();
    bar_len.groups[0].values.pop();
    let mut bar_err = bars();
    bar_err.groups[1].errors = vec![1.0];
    let mut labels = scatter();
    labels.series[0].labels.push("extra".into());
    let charts: Vec<(&str, Box<dyn Chart>)> = vec![
        ("band values", Box::new(band)),
        ("y_range", Box::new(range)),
        ("y_range", Box::new(log_range)),
        ("x_range", Box::new(nan_range)),
        ("row 2", Box::new(ragged)),
        ("x_ticks", Box::new(ticks)),
        ("range (1, 0)", Box::new(heat_range)),
        ("8 values", Box::new(bar_len)),
        ("1 errors", Box::new(bar_err)),
        ("7 labels", Box::new(labels)),
    ];
    for (what, chart) in charts {
        let err = chart.to_svg().unwrap_err();
        assert!(matches!(err, Error::Invalid { .. }), "{err}");
        assert!(err.to_string().contains(what), "{what}: {err}");
    }
}

#[test]
fn output_is_deterministic() {
    let charts: Vec<Box<dyn Chart>> =
        vec![Box::new(learning_curves()), Box::new(bars()), Box::new(heatmap()), Box::new(scatter())];
    for c in charts {
        assert_eq!(c.to_svg().unwrap(), c.to_svg().unwrap());
        assert_eq!(c.to_png().unwrap(), c.to_png().unwrap());
    }
}

fn temp_dir(tag: &str) -> PathBuf {
    let nanos =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
    std::env::temp_dir().join(format!("mazerl-report-{tag}-{}-{nanos}", std::process::id()))
}

#[test]
fn save_writes_svg_and_png() {
    let dir = temp_dir("save");
    let stem = dir.join("nested").join("fig.v2");
    bars().save(&stem).unwrap();
    let svg = std::fs::read_to_string(dir.join("nested/fig.v2.svg")).unwrap();
    assert_eq!(svg, bars().to_svg().unwrap());
    let png = std::fs::read(dir.join("nested/fig.v2.png")).unwrap();
    assert_eq!(decode(&png).0, 800);
    // A stem whose parent is a file cannot be written: an I/O error naming the path.
    let blocked = dir.join("nested/fig.v2.svg").join("x");
    match bars().save(&blocked) {
        Err(Error::Io { path, .. }) => assert!(path.contains("fig.v2.svg"), "{path}"),
        other => panic!("expected Io error, got {other:?}"),
    }
    // Bad data writes nothing.
    let empty = dir.join("empty");
    assert!(BarChart::default().save(&empty).is_err());
    assert!(!dir.join("empty.svg").exists() && !dir.join("empty.png").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// One example of each chart type and of the awkward cases, each saved and read back; with
/// `MAZERL_PLOT_DIR=/some/dir` they are written there to be looked at.
#[test]
fn gallery_saves_and_reads_back() {
    let dir = std::env::var_os("MAZERL_PLOT_DIR").map_or_else(|| temp_dir("gallery"), PathBuf::from);
    let ws = [8.0, 16.0, 32.0, 64.0, 128.0, 256.0, 512.0];
    let widths = LineChart {
        title: "DQN training time by width".into(),
        x_label: "hidden width (neurons)".into(),
        y_label: "seconds".into(),
        log_x: true,
        markers: true,
        legend: Legend::TopLeft,
        series: vec![
            Series::new("GPU", ws.iter().map(|&w| (w, 20.0 + w * 0.05)).collect()),
            Series {
                name: "CPU (rayon)".into(),
                points: ws.iter().map(|&w| (w, 5.0 + w * 0.6)).collect(),
                dashed: true,
                ..Default::default()
            },
            Series::new("paper", vec![(64.0, 84.0)]),
        ],
        ..Default::default()
    };
    let degenerate = LineChart {
        title: "Degenerate: one point, a flat line, gaps".into(),
        series: vec![
            Series::new("single", vec![(2.0, 1.0)]),
            Series::new("flat", (0..5).map(|i| (i as f64, 1.0)).collect()),
            Series::new("gaps", vec![(0.0, 1.0), (1.0, f64::NAN), (2.0, 1.0), (3.0, 1.0)]),
        ],
        legend: Legend::Outside,
        ..Default::default()
    };
    let long = "a label far too long for any chart, repeated, ".repeat(4);
    let crowded = LineChart {
        title: long.clone(),
        x_label: long.clone(),
        y_label: long.clone(),
        series: (0..12)
            .map(|i| {
                Series::new(
                    format!("seed {i}: {long}"),
                    (0..20).map(|x| (x as f64, (x * i) as f64 - 50.0)).collect(),
                )
            })
            .collect(),
        legend: Legend::Outside,
        ..Default::default()
    };
    let negative = BarChart {
        title: "Negative values, NaN bars and long categories".into(),
        categories: vec![long.clone(), "b".into(), "c".into(), "d".into()],
        groups: vec![
            BarGroup::new("mixed", vec![f64::NAN, -3.0, 2.0, 0.5]).with_errors(vec![1.0, 0.4, 0.5, f64::NAN]),
            BarGroup::new("other", vec![1.0, f64::INFINITY, -1.0, 0.0]),
        ],
        ..Default::default()
    };
    let big = Heatmap {
        title: "40 x 60 cells: labels thinned, annotations left out".into(),
        values: (0..40).map(|r| (0..60).map(|k| Some(((r * k) as f64).sqrt())).collect()).collect(),
        annotate: Some(1),
        ..Default::default()
    };
    let log_curves = LineChart { log_y: true, legend: Legend::Outside, ..learning_curves() };
    let small = LineChart { width: 320, height: 200, legend: Legend::Auto, ..learning_curves() };
    let small_bars = BarChart { width: 240, height: 160, ..bars() };
    let charts: Vec<(&str, Box<dyn Chart>)> = vec![
        ("line-small", Box::new(small)),
        ("bar-small", Box::new(small_bars)),
        ("heatmap-big", Box::new(big)),
        ("line-learning-curves", Box::new(learning_curves())),
        ("line-log-y-outside-legend", Box::new(log_curves)),
        ("line-sweep-curves", Box::new(sweep_curves())),
        ("line-crowded-long-labels", Box::new(crowded)),
        ("bar-negative", Box::new(negative)),
        ("line-log-x-width-time", Box::new(widths)),
        ("line-degenerate", Box::new(degenerate)),
        ("bar-epsilon", Box::new(bars())),
        ("heatmap-alpha-gamma", Box::new(heatmap())),
        ("scatter-width-r2", Box::new(scatter())),
    ];
    for (name, chart) in charts {
        chart.save(&dir.join(name)).unwrap();
        let png = std::fs::read(dir.join(format!("{name}.png"))).unwrap();
        let svg = std::fs::read_to_string(dir.join(format!("{name}.svg"))).unwrap();
        let (w, h, _) = decode(&png);
        assert!(svg.contains(&format!("viewBox=\"0 0 {w} {h}\"")), "{name}: PNG and SVG differ in size");
        check_xml(&svg);
    }
    if std::env::var_os("MAZERL_PLOT_DIR").is_none() {
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
