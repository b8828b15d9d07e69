//! Charts end to end: PNG and SVG of every chart type, degenerate inputs and errors.

use plotters::style::RGBColor;

use super::*;

fn pixels(chart: &dyn Chart) -> Vec<u8> {
    let mut reader = png::Decoder::new(std::io::Cursor::new(chart.to_png().unwrap())).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height, info.color_type), (800, 500, png::ColorType::Rgb));
    buf
}

/// Pixels of exactly colour `c`, and whether any in columns `xs` of rows `ys` is `c`.
fn count(px: &[u8], c: RGBColor) -> usize {
    px.chunks_exact(3).filter(|p| *p == [c.0, c.1, c.2]).count()
}

fn any_in(px: &[u8], xs: std::ops::Range<usize>, ys: std::ops::Range<usize>, c: RGBColor) -> bool {
    ys.flat_map(|y| xs.clone().map(move |x| (y * 800 + x) * 3)).any(|i| px[i..i + 3] == [c.0, c.1, c.2])
}

/// The text of every `<text>` element of the chart's SVG (plotters writes it on a line of its own).
fn texts(chart: &dyn Chart) -> Vec<String> {
    let svg = chart.to_svg().unwrap();
    assert!(svg.contains("viewBox=\"0 0 800 500\"") && svg.contains("font-family=\"sans-serif\""));
    svg.split("<text")
        .skip(1)
        .filter_map(|t| Some(t[t.find('>')? + 1..t.find("</text>")?].trim().to_string()))
        .collect()
}

fn has(chart: &dyn Chart, want: &[&str]) {
    let texts = texts(chart);
    for w in want {
        assert!(texts.iter().any(|t| t == w), "{w} not in {texts:?}");
    }
}

fn curves() -> LineChart {
    let curve = |start: f64, rate: f64| {
        (1..=300).map(|e| (e as f64, 40.0 + start * (-rate * e as f64).exp())).collect()
    };
    LineChart {
        title: "Learning curves".into(),
        x_label: "episode".into(),
        y_label: "steps per episode".into(),
        series: vec![
            Series::new("Q-learning", curve(900.0, 0.03)),
            Series::new("SARSA", curve(1100.0, 0.02)),
            Series::new("DQN", curve(700.0, 0.05)),
        ],
        ..Default::default()
    }
}

fn bars() -> BarChart {
    let greedy = vec![120.0, 85.0, 240.0, 60.0, 300.0, 150.0, 95.0, 410.0, 75.0];
    let eps = vec![100.0, 90.0, 180.0, 55.0, 210.0, 140.0, 80.0, 260.0, 70.0];
    BarChart {
        title: "Steps to converge".into(),
        categories: (1..=9).map(|c| format!("case {c}")).collect(),
        groups: vec![
            BarGroup::new("greedy", greedy.clone()).with_errors(greedy.iter().map(|v| v * 0.1).collect()),
            BarGroup::new("epsilon-greedy", eps),
        ],
        ..Default::default()
    }
}

fn heatmap() -> Heatmap {
    let (alphas, gammas) = ([0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9], [0.5, 0.7, 0.8, 0.9, 0.95, 0.99]);
    let cell = |a: f64, g: f64| (a != 0.9 || g != 0.5).then(|| (1.0 - (a - 0.3f64).abs()) * g);
    Heatmap {
        title: "Convergence rate over α × γ".into(),
        x_label: "learning rate α".into(),
        x_ticks: alphas.iter().map(|a| a.to_string()).collect(),
        y_ticks: gammas.iter().map(|g| g.to_string()).collect(),
        values: gammas.iter().map(|&g| alphas.iter().map(|&a| cell(a, g)).collect()).collect(),
        annotate: Some(2),
        colorbar_label: "fraction converged".into(),
        ..Default::default()
    }
}

/// Ten learning curves named as `sweep summary` names configurations, the legend outside.
fn sweep_curves() -> LineChart {
    let name = |i: usize| {
        format!(
            "case {}, no_epsilon={}, adaptive_alpha={}",
            i / 4 + 1,
            i % 2 == 1,
            ["null", "0.1"][i / 2 % 2]
        )
    };
    let curve = |i: usize| (1..=100).map(|e| (e as f64 * 10.0, 3000.0 / (e as f64 + i as f64))).collect();
    let series = (0..10).map(|i| Series::new(name(i), curve(i))).collect();
    LineChart {
        title: "paper-q: steps per episode".into(),
        series,
        log_y: true,
        legend: Legend::Outside,
        ..Default::default()
    }
}

#[test]
fn line_charts_show_each_series_on_nice_or_log_ticks() {
    let px = pixels(&curves());
    assert!(PALETTE[..3].iter().all(|&c| count(&px, rgb(c)) > 300), "each series is drawn");
    has(
        &curves(),
        &["Learning curves", "episode", "steps per episode", "Q-learning", "SARSA", "DQN", "100", "300"],
    );
    let series = vec![Series::new("s", (1..=1000).map(|e| (e as f64, 2000.0 / e as f64)).collect())];
    has(&LineChart { series, log_y: true, ..Default::default() }, &["1", "10", "100", "1000", "10k"]);
}

#[test]
fn lines_are_cut_at_the_plot_edge_and_broken_at_gaps() {
    let cut = LineChart {
        x_label: "width".into(),
        series: vec![Series::new("r2", vec![(1.0, 0.5), (2.0, -50.0), (3.0, 0.9)])],
        y_range: Some((-1.0, 1.0)),
        legend: Legend::Hidden,
        ..Default::default()
    };
    let px = pixels(&cut);
    assert!(any_in(&px, 0..800, 0..440, rgb(PALETTE[0])), "the line is drawn");
    // Below the plot are the tick labels and the axis title: no line there.
    assert!(!any_in(&px, 0..800, 450..500, rgb(PALETTE[0])), "the line runs past the plot");
    let points = vec![(0.0, 0.0), (1.0, 1.0), (2.0, f64::NAN), (3.0, 1.0), (4.0, 0.0)];
    let px = pixels(&LineChart { series: vec![Series::new("gap", points)], ..cut });
    let blue: Vec<usize> = (0..800).filter(|&x| any_in(&px, x..x + 1, 0..500, rgb(PALETTE[0]))).collect();
    let middle = (blue[0] + blue[blue.len() - 1]) / 2;
    assert!(!blue.contains(&middle), "no line across the NaN at x = 2 (column {middle})");
}

#[test]
fn bar_charts_draw_each_group_and_skip_nan_bars() {
    let mut chart = bars();
    let full = count(&pixels(&chart), rgb(PALETTE[0]));
    assert!(full > 2000 && count(&pixels(&chart), rgb(PALETTE[1])) > 2000);
    has(&chart, &["case 1", "case 9", "greedy", "epsilon-greedy"]);
    chart.groups[0].values[0] = f64::NAN;
    assert!(!chart.is_empty() && count(&pixels(&chart), rgb(PALETTE[0])) < full, "the NaN bar is left out");
    chart.groups[1].values[2] = -150.0;
    assert!(count(&pixels(&chart), rgb(PALETTE[1])) > 2000, "a negative bar hangs from zero");
    chart.groups.iter_mut().for_each(|g| g.values.iter_mut().for_each(|v| *v = f64::NAN));
    assert!(chart.is_empty() && matches!(chart.to_png(), Err(Error::Invalid { .. })));
}

#[test]
fn heatmaps_use_the_colour_map_and_mark_missing_cells() {
    let px = pixels(&heatmap());
    // The smallest value gets the map's first colour, the largest its last.
    assert!(count(&px, rgb(0x440154)) > 500 && count(&px, rgb(0xfde725)) > 500);
    assert!(count(&px, rgb(0xd4d4d4)) > 500, "the missing cell");
    has(&heatmap(), &["–", "0.99", "fraction converged", "learning rate α", "0.95", "0.05"]);
    // A fixed range sets the colour ends: cells at 0.5 of (0, 1) take the map's middle.
    let mid = Heatmap { values: vec![vec![Some(0.5); 3]; 2], range: Some((0.0, 1.0)), ..Default::default() };
    assert!(count(&pixels(&mid), rgb(0x21918c)) > 10_000);
}

#[test]
fn legends_wrap_long_names_and_sum_up_what_does_not_fit() {
    assert!(!texts(&LineChart { legend: Legend::Hidden, ..curves() }).contains(&"SARSA".to_string()));
    // The settings that tell sweep configurations apart come last: they must be in the legend.
    has(&sweep_curves(), &["case 1, no_epsilon=false,", "adaptive_alpha=0.1", "adaptive_alpha=null"]);
    assert!(!texts(&sweep_curves()).iter().any(|t| t.contains("more")), "all ten fit");
    let many =
        LineChart { series: sweep_curves().series.into_iter().cycle().take(30).collect(), ..sweep_curves() };
    assert!(texts(&many).iter().any(|t| t.ends_with("more")), "the rest summed up");
}

#[test]
fn degenerate_inputs_still_draw_and_bad_ones_are_errors_naming_the_chart() {
    let (nan, inf, long) = (f64::NAN, f64::INFINITY, "a label that keeps going ".repeat(20));
    let line = |p: Vec<(f64, f64)>| LineChart {
        series: vec![Series::new(&long, p)],
        markers: true,
        ..Default::default()
    };
    let heat = |r: usize, c: usize| Heatmap {
        values: vec![vec![Some(0.3); c]; r],
        annotate: Some(3),
        ..Default::default()
    };
    let bars_nan = BarChart {
        categories: vec![long.clone(), "b".into()],
        legend: Legend::Outside,
        ..Default::default()
    };
    let groups = vec![
        BarGroup::new(&long, vec![nan, -3.0]).with_errors(vec![1.0, nan]),
        BarGroup::new("", vec![inf, 0.0]),
    ];
    let charts: Vec<Box<dyn Chart>> = vec![
        Box::new(line(vec![(5.0, 5.0)])),
        Box::new(line(vec![(0.0, 0.0), (0.0, 0.0)])),
        Box::new(line(vec![(0.0, 1.0), (1.0, nan), (inf, 3.0), (5.0, -inf), (6.0, 2.0)])),
        Box::new(LineChart {
            title: long.clone(),
            y_label: long.clone(),
            legend: Legend::Outside,
            ..line(vec![(1e-9, 1e250), (2e-9, -1e250)])
        }),
        Box::new(BarChart { groups, ..bars_nan }),
        Box::new(Heatmap { x_ticks: vec![long.clone()], colorbar_label: long.clone(), ..heat(1, 1) }),
        Box::new(heat(60, 90)),
        Box::new(BarChart { size: Size(200, 150), ..bars() }),
    ];
    for chart in charts {
        chart.to_png().unwrap();
        chart.to_svg().unwrap();
    }
    let (mut ragged, mut ticks, mut heat_range, mut bar_len) = (heatmap(), heatmap(), heatmap(), bars());
    ragged.values[2].pop();
    ticks.x_ticks.pop();
    heat_range.range = Some((1.0, 0.0));
    bar_len.groups[0].values.pop();
    let cases: Vec<(Box<dyn Chart>, &str)> = vec![
        (
            Box::new(LineChart { title: "none".into(), ..Default::default() }),
            "line chart \"none\": has no data",
        ),
        (Box::new(line(vec![(nan, 1.0), (2.0, inf)])), "untitled line chart: has no data"),
        (
            Box::new(LineChart { log_y: true, y_range: Some((0.0, 10.0)), ..curves() }),
            "both positive on a log",
        ),
        (Box::new(LineChart { y_range: Some((1.0, 1.0)), ..curves() }), "y_range (1, 1)"),
        (Box::new(BarChart::default()), "untitled bar chart: has no data"),
        (
            Box::new(Heatmap { values: vec![vec![None]], ..Default::default() }),
            "untitled heatmap: has no data",
        ),
        (Box::new(ragged), "row 2 has 6 cells"),
        (Box::new(ticks), "6 x_ticks for 7 x"),
        (Box::new(heat_range), "range (1, 0)"),
        (Box::new(bar_len), "8 values and 9 errors for 9 categories"),
        (Box::new(LineChart { size: Size(199, 500), ..curves() }), "199x500 pixels; use 200x150"),
        (Box::new(BarChart { size: Size(800, 0), ..bars() }), "800x0 pixels"),
        (Box::new(Heatmap { size: Size(u32::MAX, 9000), ..heatmap() }), "4294967295x9000 pixels"),
    ];
    for (chart, what) in cases {
        for err in [chart.to_svg().unwrap_err(), chart.to_png().unwrap_err()] {
            assert!(matches!(err, Error::Invalid { .. }) && err.to_string().contains(what), "{what}: {err}");
        }
    }
}

#[test]
fn save_writes_svg_and_png_or_nothing() {
    let nanos =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
    let dir = std::env::temp_dir().join(format!("mazerl-report-{}-{nanos}", std::process::id()));
    bars().save(&dir.join("nested/fig.v2")).unwrap();
    assert_eq!(std::fs::read_to_string(dir.join("nested/fig.v2.svg")).unwrap(), bars().to_svg().unwrap());
    assert_eq!(
        std::fs::read(dir.join("nested/fig.v2.png")).unwrap(),
        bars().to_png().unwrap(),
        "deterministic"
    );
    assert!(BarChart::default().save(&dir.join("empty")).is_err(), "bad data writes nothing");
    assert!(!dir.join("empty.svg").exists() && !dir.join("empty.png").exists());
    // The PNG is averaged down from twice its size: two 2x2 blocks, black and white, and red.
    let row = [[0, 0, 0], [255, 255, 255], [255, 0, 0], [255, 0, 0]].concat();
    assert_eq!(downsample(&[row.clone(), row].concat(), 2, 1, 2), vec![128, 128, 128, 255, 0, 0]);
    std::fs::remove_dir_all(&dir).unwrap();
}
