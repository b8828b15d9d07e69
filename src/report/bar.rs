//! Layout of a [`BarChart`]: category slots along x, one bar per group in each, rising from
//! zero, with optional error bars.

use super::axis::{usable, Axis};
use super::layout::{
    self, crisp, place, widest, Entry, Frame, LegendBox, SlotLabels, Swatch, AXIS, INK, WHITE,
};
use super::plot::{check_range, extent, series_style, BarChart, BarGroup, Legend};
use super::scene::{Prim, Scene};
use crate::Result;

pub(crate) fn layout(c: &BarChart) -> Result<Scene> {
    let f = Frame {
        kind: "bar chart",
        title: &c.title,
        x_label: &c.x_label,
        y_label: &c.y_label,
        width: c.width,
        height: c.height,
    };
    f.check_size()?;
    check_range(&f, "y_range", c.y_range, false)?;
    let n = c.categories.len();
    for g in &c.groups {
        if g.values.len() != n || !(g.errors.is_empty() || g.errors.len() == n) {
            return Err(f.bad(format!(
                "group \"{}\" has {} values and {} errors for {n} categories",
                g.name,
                g.values.len(),
                g.errors.len()
            )));
        }
    }
    // A missing or non-finite error draws no error bar.
    let err =
        |g: &BarGroup, i: usize| g.errors.get(i).copied().filter(|&e| usable(e, false)).map_or(0.0, f64::abs);
    let tops = c.groups.iter().flat_map(|g| {
        g.values.iter().enumerate().filter(|(_, v)| usable(**v, false)).flat_map(move |(i, &v)| {
            let e = if usable(err(g, i), false) { err(g, i) } else { 0.0 };
            [v, v - e, v + e]
        })
    });
    let (lo, hi) = extent(tops).ok_or_else(|| f.no_data())?;
    let ya = match c.y_range {
        Some((lo, hi)) => Axis::new(lo, hi, false, false),
        None => Axis::new(lo.min(0.0), hi.max(0.0), false, true),
    };
    let y_labels = ya.labels();
    let (w, h) = (c.width as f64, c.height as f64);
    let entries = c
        .groups
        .iter()
        .enumerate()
        .map(|(i, g)| Entry {
            name: g.name.clone(),
            color: series_style(i, g.color).0,
            swatch: Swatch::Block,
        })
        .collect();
    let legend = LegendBox::new(entries, c.legend, w, h);
    let outside = legend.as_ref().filter(|_| c.legend == Legend::Outside).map_or(0.0, |l| l.outside_width());
    let mut plot = f.plot_area(widest(&y_labels), outside);
    let slot = (plot.x1 - plot.x0) / n as f64;
    let centers: Vec<f64> = (0..n).map(|k| plot.x0 + slot * (k as f64 + 0.5)).collect();
    let names = SlotLabels::new(&c.categories, &centers, w);
    plot.y1 -= names.extra_height();

    let mut s = Scene::new(c.width, c.height);
    s.rect(0.0, 0.0, w, h, WHITE);
    layout::draw_y_axis(&mut s, &plot, &ya, &y_labels);
    let ng = c.groups.len().max(1) as f64;
    let bar_w = slot * 0.8 / ng;
    let ypx = |v: f64| place(&ya, v, plot.y1, plot.y0).clamp(plot.y0, plot.y1);
    let base = ypx(0.0).round();
    names.draw(&mut s, &centers, plot.y1);
    let data_from = s.items.len();
    for (gi, g) in c.groups.iter().enumerate() {
        let color = series_style(gi, g.color).0;
        s.group("series");
        for (c, &v) in g.values.iter().enumerate() {
            if !usable(v, false) {
                continue;
            }
            let x0 = plot.x0 + slot * (c as f64 + 0.1) + bar_w * gi as f64;
            let (bx0, bx1) = (x0.round(), (x0 + bar_w).round() - if bar_w >= 6.0 { 1.0 } else { 0.0 });
            let top = ypx(v).round();
            let (y0, y1) = (top.min(base), top.max(base));
            if bx1 > bx0 {
                s.push(Prim::Rect {
                    x: bx0,
                    y: y0,
                    w: bx1 - bx0,
                    h: (y1 - y0).max(1.0),
                    fill: color,
                    alpha: 255,
                });
            }
            let e = err(g, c);
            if usable(e, false) && e > 0.0 {
                let cx = ((bx0 + bx1) / 2.0).round();
                let (ylo, yhi) = (ypx(v - e), ypx(v + e));
                let cap = (bar_w * 0.2).clamp(2.0, 8.0).round();
                s.line(vec![(cx, ylo), (cx, yhi)], INK, 2.0);
                for y in [ylo, yhi] {
                    if y > plot.y0 && y < plot.y1 {
                        s.line(vec![(cx - cap, y.round()), (cx + cap, y.round())], INK, 2.0);
                    }
                }
            }
        }
        s.end_group();
    }
    if ya.lo < 0.0 && ya.hi > 0.0 {
        s.line(vec![(plot.x0, crisp(base)), (plot.x1, crisp(base))], AXIS, 1.0);
    }
    layout::draw_box(&mut s, &plot);
    if let Some(l) = &legend {
        l.place(&mut s, &plot, c.legend, data_from);
    }
    f.draw_titles(&mut s, &plot);
    Ok(s)
}
