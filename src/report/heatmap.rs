//! Layout of a [`Heatmap`]: a grid of cells coloured by value, row and column labels, optional
//! per-cell annotations, and a colour bar with the range's ends.

use super::axis::{usable, Axis, Format, Rect};
use super::layout::{
    self, contrast, crisp, line_height, viridis, widest, Frame, SlotLabels, AXIS, INK, MISSING, PAD, TEXT,
    WHITE,
};
use super::plot::{extent, Heatmap};
use super::scene::{fit_text, text_width, Anchor, Prim, Rgb, Scene};
use crate::Result;

/// Width of the colour bar and the gap before it.
const BAR_W: f64 = 20.0;
const BAR_GAP: f64 = 18.0;
/// Strips the colour bar is drawn with.
const STRIPS: usize = 64;
const MISSING_INK: Rgb = Rgb::hex(0x555555);

pub(crate) fn layout(c: &Heatmap) -> Result<Scene> {
    let f = Frame {
        kind: "heatmap",
        title: &c.title,
        x_label: &c.x_label,
        y_label: &c.y_label,
        width: c.width,
        height: c.height,
    };
    f.check_size()?;
    let rows = c.values.len();
    let cols = c.values.first().map_or(0, Vec::len);
    if let Some((i, r)) = c.values.iter().enumerate().find(|(_, r)| r.len() != cols) {
        return Err(f.bad(format!("row {i} has {} cells where row 0 has {cols}", r.len())));
    }
    if !c.x_ticks.is_empty() && c.x_ticks.len() != cols {
        return Err(f.bad(format!("{} x_ticks for {cols} columns", c.x_ticks.len())));
    }
    if !c.y_ticks.is_empty() && c.y_ticks.len() != rows {
        return Err(f.bad(format!("{} y_ticks for {rows} rows", c.y_ticks.len())));
    }
    let cell = |r: usize, k: usize| c.values[r][k].filter(|&v| usable(v, false));
    let data = extent((0..rows).flat_map(|r| (0..cols).filter_map(move |k| cell(r, k))));
    let (lo, hi) = match (c.range, data) {
        (Some((lo, hi)), _) if !(usable(lo, false) && usable(hi, false) && lo < hi) => {
            return Err(f.bad(format!("range ({lo}, {hi}) must be two finite values, low below high")))
        }
        (Some(r), Some(_)) => r,
        (None, Some(r)) => r,
        (_, None) => return Err(f.no_data()),
    };
    let frac = |v: f64| if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
    let fmt_ends = match c.annotate {
        Some(d) => Format::fixed(d),
        None => Format::for_values(&[lo, hi], Some(Axis::new(lo, hi, false, false).step / 10.0)),
    };
    let (lo_label, hi_label) = (fmt_ends.format(lo), fmt_ends.format(hi));

    let (w, h) = (c.width as f64, c.height as f64);
    let label = |ticks: &[String], i: usize| ticks.get(i).cloned().unwrap_or_else(|| i.to_string());
    let y_names: Vec<String> = (0..rows).map(|r| fit_text(&label(&c.y_ticks, r), 2, w * 0.25)).collect();
    let mut right = BAR_GAP + BAR_W + 8.0 + widest(&[lo_label.clone(), hi_label.clone()]);
    if !c.colorbar_label.is_empty() {
        right += 12.0 + TEXT;
    }
    let mut plot = f.plot_area(widest(&y_names), right);
    let x_names: Vec<String> = (0..cols).map(|k| label(&c.x_ticks, k)).collect();
    let centers: Vec<f64> =
        (0..cols).map(|k| plot.x0 + (plot.x1 - plot.x0) * (k as f64 + 0.5) / cols as f64).collect();
    let x_names = SlotLabels::new(&x_names, &centers, w);
    plot.y1 -= x_names.extra_height();

    let mut s = Scene::new(c.width, c.height);
    s.rect(0.0, 0.0, w, h, WHITE);
    // Cell edges on whole pixels, so neighbouring cells neither gap nor overlap.
    let xs: Vec<f64> =
        (0..=cols).map(|k| (plot.x0 + (plot.x1 - plot.x0) * k as f64 / cols as f64).round()).collect();
    let ys: Vec<f64> =
        (0..=rows).map(|r| (plot.y0 + (plot.y1 - plot.y0) * r as f64 / rows as f64).round()).collect();
    let annotate = c.annotate.map(Format::fixed);
    s.group("cells");
    for r in 0..rows {
        for k in 0..cols {
            let (x0, x1, y0, y1) = (xs[k], xs[k + 1], ys[r], ys[r + 1]);
            let (fill, text) = match cell(r, k) {
                Some(v) => (viridis(frac(v)), annotate.map(|a| a.format(v))),
                None => (MISSING, Some("–".to_string())),
            };
            s.rect(x0, y0, x1 - x0, y1 - y0, fill);
            if let Some(text) = text {
                let ink = if cell(r, k).is_some() { contrast(fill) } else { MISSING_INK };
                cell_text(&mut s, &Rect { x0, y0, x1, y1 }, text, ink);
            }
        }
    }
    s.end_group();
    // Rows too thin for a label each get one every few rows.
    let row_h = (plot.y1 - plot.y0) / rows as f64;
    let every = ((TEXT + 4.0) / row_h.max(1.0)).ceil().max(1.0) as usize;
    for (r, name) in y_names.iter().enumerate().step_by(every) {
        let cy = (ys[r] + ys[r + 1]) / 2.0;
        s.line(vec![(plot.x0 - 5.0, crisp(cy)), (plot.x0, crisp(cy))], AXIS, 1.0);
        s.text(plot.x0 - 9.0, (cy + TEXT / 2.0).round(), name.clone(), Anchor::End, INK);
    }
    x_names.draw(&mut s, &centers, plot.y1);
    layout::draw_box(&mut s, &plot);

    // The colour bar: high values at the top, strips on whole pixels.
    let bx = plot.x1 + BAR_GAP;
    let (by0, by1) = (plot.y0, plot.y1);
    s.group("colorbar");
    for i in 0..STRIPS {
        let ya = (by0 + (by1 - by0) * i as f64 / STRIPS as f64).round();
        let yb = (by0 + (by1 - by0) * (i + 1) as f64 / STRIPS as f64).round();
        let t = 1.0 - (i as f64 + 0.5) / STRIPS as f64;
        s.rect(bx, ya, BAR_W, yb - ya, viridis(t));
    }
    let (fx0, fy0, fx1, fy1) = (bx - 0.5, by0 - 0.5, bx + BAR_W + 0.5, by1 + 0.5);
    s.line(vec![(fx0, fy0), (fx1, fy0), (fx1, fy1), (fx0, fy1), (fx0, fy0)], AXIS, 1.0);
    let lx = bx + BAR_W + 6.0;
    s.text(lx, by0 + TEXT, hi_label, Anchor::Start, INK);
    s.text(lx, by1, lo_label.clone(), Anchor::Start, INK);
    if !c.colorbar_label.is_empty() {
        let x = (lx + widest(&[lo_label, fmt_ends.format(hi)]) + 10.0 + TEXT).min(w - PAD);
        let text = fit_text(&c.colorbar_label, 2, by1 - by0);
        s.push(Prim::Text {
            x,
            y: ((by0 + by1) / 2.0).round(),
            text,
            scale: 2,
            color: INK,
            anchor: Anchor::Middle,
            rotated: true,
            bold: false,
        });
    }
    s.end_group();
    f.draw_titles(&mut s, &plot);
    Ok(s)
}

/// Writes `text` centred in a cell at the largest font scale (2, else 1) it fits; not at all
/// when it fits neither.
fn cell_text(s: &mut Scene, cell: &Rect, text: String, color: Rgb) {
    let (cw, ch) = (cell.x1 - cell.x0, cell.y1 - cell.y0);
    for scale in [2u32, 1] {
        let th = line_height() * scale as f64 / 2.0;
        if text_width(&text, scale) + 4.0 <= cw && th + 2.0 <= ch {
            let cap = 7.0 * scale as f64;
            s.push(Prim::Text {
                x: ((cell.x0 + cell.x1) / 2.0).round(),
                y: ((cell.y0 + cell.y1) / 2.0 + cap / 2.0).round(),
                text,
                scale,
                color,
                anchor: Anchor::Middle,
                rotated: false,
                bold: false,
            });
            return;
        }
    }
}
