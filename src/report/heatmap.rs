//! [`Heatmap`]: a grid of cells coloured by value (viridis), row and column labels, optional
//! per-cell annotations, and a colour bar with the range's ends.

use plotters::coord::Shift;
use plotters::drawing::DrawingArea;
use plotters::prelude::DrawingBackend;
use plotters::style::text_anchor::HPos;
use plotters::style::{RGBColor, WHITE};

use super::axis::{usable, Axis, Format, Rect};
use super::frame::{draw_box, fill, rule, Frame, SlotLabels, PAD, TICK};
use super::render::{self, DrawResult, Plan, Target};
use super::style::{contrast, viridis, AXIS, INK, MISSING, MISSING_INK};
use super::text::{fit, widest, width, Label, CAP, DESCENT, SMALL, TEXT};
use super::xy::extent;
use super::{Chart, DEFAULT_HEIGHT, DEFAULT_WIDTH};
use crate::Result;

/// Width of the colour bar and the gap before it.
const BAR_W: f64 = 20.0;
const BAR_GAP: f64 = 18.0;
/// Strips the colour bar is drawn with.
const STRIPS: usize = 64;

/// A matrix of values shown as coloured cells (viridis), e.g. convergence rate over alpha and
/// gamma. Row 0 is drawn at the top, as a table reads.
#[derive(Debug, Clone, PartialEq)]
pub struct Heatmap {
    /// Title over the plot; also how errors name the chart.
    pub title: String,
    /// Title of the x axis.
    pub x_label: String,
    /// Title of the y axis.
    pub y_label: String,
    /// Column labels (x); empty for the column numbers, otherwise one per column.
    pub x_ticks: Vec<String>,
    /// Row labels (y); empty for the row numbers, otherwise one per row.
    pub y_ticks: Vec<String>,
    /// Rows of cells, all the same length; `None` (or a non-finite value) is a grey cell marked
    /// "–".
    pub values: Vec<Vec<Option<f64>>>,
    /// Values mapped to the ends of the colour map; `None` uses the data's minimum and maximum.
    pub range: Option<(f64, f64)>,
    /// Write each cell's value with this many decimals (where it fits in the cell).
    pub annotate: Option<usize>,
    /// Label beside the colour bar.
    pub colorbar_label: String,
    /// Width in pixels (200 to 8192).
    pub width: u32,
    /// Height in pixels (150 to 8192).
    pub height: u32,
}

impl Default for Heatmap {
    fn default() -> Self {
        Heatmap {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            x_ticks: Vec::new(),
            y_ticks: Vec::new(),
            values: Vec::new(),
            range: None,
            annotate: None,
            colorbar_label: String::new(),
            width: DEFAULT_WIDTH,
            height: DEFAULT_HEIGHT,
        }
    }
}

impl Heatmap {
    fn plan(&self) -> Result<HeatPlan> {
        let f = Frame {
            kind: "heatmap",
            title: &self.title,
            x_label: &self.x_label,
            y_label: &self.y_label,
            width: self.width,
            height: self.height,
        };
        f.check()?;
        let rows = self.values.len();
        let cols = self.values.first().map_or(0, Vec::len);
        if let Some((i, r)) = self.values.iter().enumerate().find(|(_, r)| r.len() != cols) {
            return Err(f.bad(format!("row {i} has {} cells where row 0 has {cols}", r.len())));
        }
        if !self.x_ticks.is_empty() && self.x_ticks.len() != cols {
            return Err(f.bad(format!("{} x_ticks for {cols} columns", self.x_ticks.len())));
        }
        if !self.y_ticks.is_empty() && self.y_ticks.len() != rows {
            return Err(f.bad(format!("{} y_ticks for {rows} rows", self.y_ticks.len())));
        }
        let cell = |r: usize, k: usize| self.values[r][k].filter(|&v| usable(v, false));
        let data = extent((0..rows).flat_map(|r| (0..cols).filter_map(move |k| cell(r, k))));
        let (lo, hi) = match (self.range, data) {
            (Some((lo, hi)), _) if !(usable(lo, false) && usable(hi, false) && lo < hi) => {
                return Err(f.bad(format!("range ({lo}, {hi}) must be two finite values, low below high")))
            }
            (Some(r), Some(_)) | (None, Some(r)) => r,
            (_, None) => return Err(f.no_data()),
        };
        let frac = |v: f64| if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
        let ends = match self.annotate {
            Some(d) => Format::fixed(d),
            None => Format::for_values(&[lo, hi], Some(Axis::new(lo, hi, false, false).step / 10.0)),
        };
        let (lo_label, hi_label) = (ends.format(lo), ends.format(hi));

        let w = self.width as f64;
        let label = |ticks: &[String], i: usize| ticks.get(i).cloned().unwrap_or_else(|| i.to_string());
        let y_names: Vec<String> = (0..rows).map(|r| fit(&label(&self.y_ticks, r), TEXT, w * 0.25)).collect();
        let bar_labels_w = widest(&[&lo_label, &hi_label], TEXT);
        let mut right = BAR_GAP + BAR_W + 6.0 + bar_labels_w;
        if !self.colorbar_label.is_empty() {
            right += 10.0 + (CAP + DESCENT) * TEXT;
        }
        let x_names: Vec<String> = (0..cols).map(|k| label(&self.x_ticks, k)).collect();
        let slots_for = |plot: &Rect| {
            let centers: Vec<f64> =
                (0..cols).map(|k| plot.x0 + (plot.x1 - plot.x0) * (k as f64 + 0.5) / cols as f64).collect();
            let names = SlotLabels::new(&x_names, &centers, w);
            (centers, names)
        };
        let first = f.plot_area(widest(&y_names, TEXT), right, 0.0);
        let plot = f.plot_area(widest(&y_names, TEXT), right, slots_for(&first).1.height());
        let (centers, x_names) = slots_for(&plot);

        // Cell edges on whole pixels, so neighbouring cells neither gap nor overlap.
        let xs: Vec<f64> =
            (0..=cols).map(|k| (plot.x0 + (plot.x1 - plot.x0) * k as f64 / cols as f64).round()).collect();
        let ys: Vec<f64> =
            (0..=rows).map(|r| (plot.y0 + (plot.y1 - plot.y0) * r as f64 / rows as f64).round()).collect();
        let annotate = self.annotate.map(Format::fixed);
        let mut cells = Vec::new();
        let mut labels = Vec::new();
        for r in 0..rows {
            for k in 0..cols {
                let rect = Rect { x0: xs[k], y0: ys[r], x1: xs[k + 1], y1: ys[r + 1] };
                let (fill, text, ink) = match cell(r, k) {
                    Some(v) => (viridis(frac(v)), annotate.map(|a| a.format(v)), contrast(viridis(frac(v)))),
                    None => (MISSING, Some("–".to_string()), MISSING_INK),
                };
                cells.push((rect, fill));
                labels.extend(text.and_then(|text| cell_text(&rect, text, ink)));
            }
        }
        // Rows too thin for a label each get one every few rows.
        let row_h = (plot.y1 - plot.y0) / rows as f64;
        let every = ((TEXT + 4.0) / row_h.max(1.0)).ceil().max(1.0) as usize;
        let mut row_ticks = Vec::new();
        for (r, name) in y_names.into_iter().enumerate().step_by(every) {
            let cy = (ys[r] + ys[r + 1]) / 2.0;
            row_ticks.push(cy);
            labels.push(Label::new(name, (plot.x0 - 2.0 * TICK, cy + CAP * TEXT / 2.0), HPos::Right, INK));
        }

        // The colour bar: high values at the top, strips on whole pixels.
        let bx = plot.x1 + BAR_GAP;
        let (by0, by1) = (plot.y0, plot.y1);
        let strips = (0..STRIPS)
            .map(|i| {
                let ya = (by0 + (by1 - by0) * i as f64 / STRIPS as f64).round();
                let yb = (by0 + (by1 - by0) * (i + 1) as f64 / STRIPS as f64).round();
                (
                    Rect { x0: bx, y0: ya, x1: bx + BAR_W, y1: yb },
                    viridis(1.0 - (i as f64 + 0.5) / STRIPS as f64),
                )
            })
            .collect();
        let lx = bx + BAR_W + 6.0;
        labels.push(Label::new(hi_label, (lx, by0 + CAP * TEXT), HPos::Left, INK));
        labels.push(Label::new(lo_label, (lx, by1), HPos::Left, INK));
        if !self.colorbar_label.is_empty() {
            let x = (lx + bar_labels_w + 10.0 + CAP * TEXT).min(w - PAD - DESCENT * TEXT);
            let text = fit(&self.colorbar_label, TEXT, by1 - by0);
            labels.push(Label::new(text, (x, ((by0 + by1) / 2.0).round()), HPos::Center, INK).up());
        }
        labels.extend(f.titles(&plot));
        let bar = Rect { x0: bx, y0: by0, x1: bx + BAR_W, y1: by1 };
        Ok(HeatPlan {
            name: f.name(),
            size: (self.width, self.height),
            plot,
            cells,
            row_ticks,
            centers,
            x_names,
            strips,
            bar,
            labels,
        })
    }
}

impl Chart for Heatmap {
    fn to_svg(&self) -> Result<String> {
        render::svg(&self.plan()?)
    }

    fn to_png(&self) -> Result<Vec<u8>> {
        render::png(&self.plan()?)
    }
}

/// `text` centred in a cell at the largest size ([`TEXT`], else [`SMALL`]) it fits; `None` when
/// it fits neither.
fn cell_text(cell: &Rect, text: String, color: RGBColor) -> Option<Label> {
    let (cw, ch) = (cell.x1 - cell.x0, cell.y1 - cell.y0);
    let size = [TEXT, SMALL]
        .into_iter()
        .find(|&s| width(&text, s) + 4.0 <= cw && (CAP + DESCENT) * s + 2.0 <= ch)?;
    let at = ((cell.x0 + cell.x1) / 2.0, (cell.y0 + cell.y1) / 2.0 + CAP * size / 2.0);
    Some(Label::new(text, at, HPos::Center, color).size(size))
}

#[derive(Debug)]
struct HeatPlan {
    name: String,
    size: (u32, u32),
    plot: Rect,
    cells: Vec<(Rect, RGBColor)>,
    /// Heights of the labelled rows' middles.
    row_ticks: Vec<f64>,
    /// Columns' middles and their labels.
    centers: Vec<f64>,
    x_names: SlotLabels,
    strips: Vec<(Rect, RGBColor)>,
    bar: Rect,
    /// Cell annotations, row labels, the colour bar's labels and the titles.
    labels: Vec<Label>,
}

impl Plan for HeatPlan {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, t: Target) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        for (r, color) in self.cells.iter().chain(&self.strips) {
            fill(root, t, r, *color)?;
        }
        for &cy in &self.row_ticks {
            rule(root, t, (self.plot.x0 - TICK - 1.0, cy), TICK, true, AXIS)?;
        }
        self.x_names.draw(root, t, &self.centers, self.plot.y1)?;
        draw_box(root, t, &self.plot)?;
        draw_box(root, t, &self.bar)?;
        self.labels.iter().try_for_each(|l| l.draw(root, t))
    }
}
