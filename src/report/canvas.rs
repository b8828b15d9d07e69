//! The two backends of a [`Scene`]: an SVG string and an RGB raster encoded as PNG. Both draw the
//! primitives in list order with the same geometry; the raster has no anti-aliasing (a pixel is
//! painted when its centre is covered), so every series keeps its exact colour in the PNG.

use std::fmt::Write as _;

use super::font;
use super::scene::{Anchor, Prim, Rgb, Scene};
use crate::{Error, Result};

/// SVG font stack: monospace faces whose advance is 0.6 em, matching the bitmap font's metrics.
const FONT_FAMILY: &str = "DejaVu Sans Mono, Menlo, Consolas, Liberation Mono, monospace";

/// Escapes the five XML special characters.
pub fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            // Control characters are not allowed in XML 1.0 at all.
            c if (c as u32) < 0x20 && c != '\t' => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

/// A coordinate with at most two decimals and no trailing zeros, so output is short and stable.
fn num(v: f64) -> String {
    let v = if v.is_finite() { (v * 100.0).round() / 100.0 } else { 0.0 };
    let s = format!("{v:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

fn points_attr(points: &[(f64, f64)]) -> String {
    let parts: Vec<String> = points.iter().map(|&(x, y)| format!("{},{}", num(x), num(y))).collect();
    parts.join(" ")
}

fn opacity_attr(name: &str, alpha: u8) -> String {
    if alpha == 255 {
        String::new()
    } else {
        format!(" {name}=\"{:.3}\"", alpha as f64 / 255.0)
    }
}

impl Scene {
    /// The scene as a standalone SVG document.
    pub fn to_svg(&self) -> String {
        let mut s = String::new();
        let (w, h) = (self.width, self.height);
        let _ = writeln!(
            s,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" \
             font-family=\"{FONT_FAMILY}\">"
        );
        for item in &self.items {
            match item {
                Prim::Rect { x, y, w, h, fill, alpha } => {
                    let _ = writeln!(
                        s,
                        "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"{}\"{}/>",
                        num(*x),
                        num(*y),
                        num(w.max(0.0)),
                        num(h.max(0.0)),
                        fill.css(),
                        opacity_attr("fill-opacity", *alpha)
                    );
                }
                Prim::Polyline { points, color, width, dash } => {
                    let dash =
                        dash.map_or(String::new(), |d| format!(" stroke-dasharray=\"{0} {0}\"", num(d)));
                    let _ = writeln!(
                        s,
                        "<polyline points=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"{}\" \
                         stroke-linejoin=\"round\" stroke-linecap=\"{}\"{dash}/>",
                        points_attr(points),
                        color.css(),
                        num(*width),
                        if *width > 1.0 { "round" } else { "square" },
                    );
                }
                Prim::Polygon { points, fill, alpha } => {
                    let _ = writeln!(
                        s,
                        "<polygon points=\"{}\" fill=\"{}\" fill-rule=\"evenodd\" stroke=\"none\"{}/>",
                        points_attr(points),
                        fill.css(),
                        opacity_attr("fill-opacity", *alpha)
                    );
                }
                Prim::Circle { cx, cy, r, fill } => {
                    let _ = writeln!(
                        s,
                        "<circle cx=\"{}\" cy=\"{}\" r=\"{}\" fill=\"{}\"/>",
                        num(*cx),
                        num(*cy),
                        num(*r),
                        fill.css()
                    );
                }
                Prim::Text { x, y, text, scale, color, anchor, rotated, bold } => {
                    let anchor = match anchor {
                        Anchor::Start => "start",
                        Anchor::Middle => "middle",
                        Anchor::End => "end",
                    };
                    let rotate = if *rotated {
                        format!(" transform=\"rotate(-90 {} {})\"", num(*x), num(*y))
                    } else {
                        String::new()
                    };
                    let weight = if *bold { " font-weight=\"bold\"" } else { "" };
                    let _ = writeln!(
                        s,
                        "<text x=\"{}\" y=\"{}\" font-size=\"{}\" fill=\"{}\" text-anchor=\"{anchor}\"{weight}{rotate} \
                         xml:space=\"preserve\">{}</text>",
                        num(*x),
                        num(*y),
                        10 * scale,
                        color.css(),
                        xml_escape(text)
                    );
                }
                Prim::Group(class) => {
                    let _ = writeln!(s, "<g class=\"{}\">", xml_escape(class));
                }
                Prim::EndGroup => s.push_str("</g>\n"),
            }
        }
        s.push_str("</svg>\n");
        s
    }

    /// The scene rasterised to a packed 8-bit RGB buffer, row by row.
    pub fn to_rgb(&self) -> Vec<u8> {
        let mut c = Raster::new(self.width, self.height);
        for item in &self.items {
            match item {
                Prim::Rect { x, y, w, h, fill, alpha } => {
                    c.fill_rect(*x, *y, *x + *w, *y + *h, *fill, *alpha)
                }
                Prim::Polyline { points, color, width, dash } => c.polyline(points, *color, *width, *dash),
                Prim::Polygon { points, fill, alpha } => c.fill_polygon(points, *fill, *alpha),
                Prim::Circle { cx, cy, r, fill } => c.disc(*cx, *cy, *r, *fill),
                Prim::Text { x, y, text, scale, color, anchor, rotated, bold } => {
                    c.text(*x, *y, text, *scale, *color, *anchor, *rotated);
                    if *bold {
                        // Faux bold: the same glyphs again one pixel along the reading direction.
                        let (bx, by) = if *rotated { (*x, *y - 1.0) } else { (*x + 1.0, *y) };
                        c.text(bx, by, text, *scale, *color, *anchor, *rotated);
                    }
                }
                Prim::Group(_) | Prim::EndGroup => {}
            }
        }
        c.data
    }

    /// The scene as a PNG file's bytes (8-bit RGB).
    pub fn to_png(&self) -> Result<Vec<u8>> {
        let data = self.to_rgb();
        let mut out = Vec::new();
        let err = |e: png::EncodingError| Error::setting("png output", e.to_string());
        let mut encoder = png::Encoder::new(&mut out, self.width, self.height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(err)?;
        writer.write_image_data(&data).map_err(err)?;
        writer.finish().map_err(err)?;
        Ok(out)
    }
}

/// An RGB pixel buffer with the handful of fills the scene needs. Every operation tolerates
/// coordinates outside the canvas (and non-finite ones) by drawing nothing there.
struct Raster {
    w: i64,
    h: i64,
    data: Vec<u8>,
}

/// Pixel index of a coordinate, saturated far outside the canvas (NaN maps to 0, harmlessly).
fn px(v: f64) -> i64 {
    v.clamp(-1e6, 1e6).floor() as i64
}

impl Raster {
    fn new(w: u32, h: u32) -> Self {
        Raster { w: w as i64, h: h as i64, data: vec![255; w as usize * h as usize * 3] }
    }

    fn blend(&mut self, x: i64, y: i64, c: Rgb, alpha: u8) {
        if x < 0 || y < 0 || x >= self.w || y >= self.h {
            return;
        }
        let i = ((y * self.w + x) * 3) as usize;
        if alpha == 255 {
            self.data[i..i + 3].copy_from_slice(&[c.0, c.1, c.2]);
            return;
        }
        let a = alpha as u32;
        for (k, src) in [c.0, c.1, c.2].into_iter().enumerate() {
            let dst = self.data[i + k] as u32;
            self.data[i + k] = ((src as u32 * a + dst * (255 - a) + 127) / 255) as u8;
        }
    }

    /// Paints the pixels whose centres lie in `[x0, x1) x [y0, y1)`.
    fn fill_rect(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, c: Rgb, alpha: u8) {
        let (ix0, ix1) = (px(x0 + 0.5).max(0), px(x1 + 0.5).min(self.w));
        let (iy0, iy1) = (px(y0 + 0.5).max(0), px(y1 + 0.5).min(self.h));
        for y in iy0..iy1 {
            for x in ix0..ix1 {
                self.blend(x, y, c, alpha);
            }
        }
    }

    /// Paints the pixels whose centres lie within `r` of `(cx, cy)`.
    fn disc(&mut self, cx: f64, cy: f64, r: f64, c: Rgb) {
        if !(cx.is_finite() && cy.is_finite() && r.is_finite()) || r <= 0.0 {
            return;
        }
        let (x0, x1) = (px(cx - r).max(0), px(cx + r).min(self.w - 1));
        let (y0, y1) = (px(cy - r).max(0), px(cy + r).min(self.h - 1));
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (dx, dy) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
                if dx * dx + dy * dy <= r * r + 1e-9 {
                    self.blend(x, y, c, 255);
                }
            }
        }
    }

    /// Strokes a polyline by stamping a disc of the line's width every half pixel along it;
    /// dashes follow the distance travelled, continuing across vertices as SVG's do.
    fn polyline(&mut self, points: &[(f64, f64)], c: Rgb, width: f64, dash: Option<f64>) {
        let r = (width.max(1.0)) / 2.0;
        let mut travelled = 0.0;
        for seg in points.windows(2) {
            let ((x0, y0), (x1, y1)) = (seg[0], seg[1]);
            if !(x0.is_finite() && y0.is_finite() && x1.is_finite() && y1.is_finite()) {
                continue;
            }
            let len = (x1 - x0).hypot(y1 - y0);
            // Segments far off the canvas are skipped rather than walked.
            let off = |a: f64, b: f64, max: i64| a.max(b) < -width || a.min(b) > max as f64 + width;
            if off(x0, x1, self.w) || off(y0, y1, self.h) || len > 1e5 {
                travelled += len;
                continue;
            }
            let steps = (len * 2.0).ceil().max(1.0) as usize;
            for k in 0..=steps {
                let t = k as f64 / steps as f64;
                if let Some(d) = dash {
                    if d > 0.0 && ((travelled + t * len) / d).floor() as i64 % 2 == 1 {
                        continue;
                    }
                }
                self.disc(x0 + t * (x1 - x0), y0 + t * (y1 - y0), r, c);
            }
            travelled += len;
        }
    }

    /// Fills a polygon by scanlines (even-odd rule), blending each covered pixel exactly once so
    /// translucent bands have an even tint.
    fn fill_polygon(&mut self, points: &[(f64, f64)], c: Rgb, alpha: u8) {
        if points.len() < 3 || points.iter().any(|(x, y)| !x.is_finite() || !y.is_finite()) {
            return;
        }
        let ymin = points.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        let ymax = points.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        let mut xs = Vec::new();
        for y in px(ymin).max(0)..=px(ymax).min(self.h - 1) {
            let yc = y as f64 + 0.5;
            xs.clear();
            for i in 0..points.len() {
                let (a, b) = (points[i], points[(i + 1) % points.len()]);
                if (a.1 <= yc && yc < b.1) || (b.1 <= yc && yc < a.1) {
                    xs.push(a.0 + (yc - a.1) / (b.1 - a.1) * (b.0 - a.0));
                }
            }
            xs.sort_by(f64::total_cmp);
            for pair in xs.chunks_exact(2) {
                for x in px(pair[0] + 0.5).max(0)..px(pair[1] + 0.5).min(self.w) {
                    self.blend(x, y, c, alpha);
                }
            }
        }
    }

    /// Draws `text` with the bitmap font; `(x, y)` is the anchor on the baseline.
    fn text(&mut self, x: f64, y: f64, text: &str, scale: u32, c: Rgb, anchor: Anchor, rotated: bool) {
        let s = scale.max(1) as i64;
        let width = text.chars().count() as i64 * font::ADVANCE as i64 * s;
        let start = match anchor {
            Anchor::Start => 0,
            Anchor::Middle => -width / 2,
            Anchor::End => -width,
        };
        let (ax, ay) = (px(x + 0.5), px(y + 0.5));
        for (i, ch) in text.chars().enumerate() {
            let glyph = font::glyph(ch);
            let u0 = start + i as i64 * font::ADVANCE as i64 * s;
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..font::GLYPH_W {
                    if bits & (1 << (font::GLYPH_W - 1 - col)) == 0 {
                        continue;
                    }
                    // (u, v): along the text and down from the baseline, in canvas pixels.
                    let u = u0 + col as i64 * s;
                    let v = (row as i64 - font::ASCENT as i64) * s;
                    for dv in 0..s {
                        for du in 0..s {
                            let (pu, pv) = (u + du, v + dv);
                            // A quarter turn counter-clockwise: along the text goes up the canvas.
                            let (gx, gy) = if rotated { (ax + pv, ay - pu - 1) } else { (ax + pu, ay + pv) };
                            self.blend(gx, gy, c, 255);
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn report_xml_escape_covers_all_five() {
        assert_eq!(xml_escape("a&b<c>d\"e'f"), "a&amp;b&lt;c&gt;d&quot;e&apos;f");
    }

    #[test]
    fn report_num_is_short_and_stable() {
        assert_eq!(num(1.0), "1");
        assert_eq!(num(1.5), "1.5");
        assert_eq!(num(-0.001), "0");
        assert_eq!(num(f64::NAN), "0");
        assert_eq!(num(2.345), "2.35");
    }

    #[test]
    fn report_raster_primitives_tolerate_wild_coordinates() {
        let mut s = Scene::new(20, 10);
        s.rect(-5.0, -5.0, 1e12, f64::NAN, Rgb(0, 0, 0));
        s.push(Prim::Polygon {
            points: vec![(0.0, 0.0), (f64::INFINITY, 1.0), (1.0, 2.0)],
            fill: Rgb(0, 0, 0),
            alpha: 9,
        });
        s.push(Prim::Circle { cx: 1e300, cy: 0.0, r: 5.0, fill: Rgb(0, 0, 0) });
        s.push(Prim::Circle { cx: 5.0, cy: 5.0, r: f64::NAN, fill: Rgb(0, 0, 0) });
        s.text(-100.0, 1e9, "far away", Anchor::Middle, Rgb(0, 0, 0));
        s.line(vec![(f64::NAN, 0.0), (1e300, -1e300), (3.0, 3.0), (15.0, 8.0)], Rgb(1, 2, 3), 2.0);
        let rgb = s.to_rgb();
        assert_eq!(rgb.len(), 20 * 10 * 3);
        assert!(rgb.chunks(3).any(|p| p == [1, 2, 3]));
    }

    #[test]
    fn report_raster_rect_covers_pixel_centres() {
        let mut s = Scene::new(4, 4);
        s.rect(1.0, 1.0, 2.0, 2.0, Rgb(0, 0, 0));
        let rgb = s.to_rgb();
        let dark: Vec<usize> = (0..16).filter(|i| rgb[i * 3] == 0).collect();
        assert_eq!(dark, vec![5, 6, 9, 10]);
    }

    #[test]
    fn report_rotated_text_reads_bottom_to_top() {
        let mut s = Scene::new(40, 40);
        s.push(Prim::Text {
            x: 20.0,
            y: 20.0,
            text: "I".into(),
            scale: 1,
            color: Rgb(0, 0, 0),
            anchor: Anchor::Start,
            rotated: true,
            bold: false,
        });
        let rgb = s.to_rgb();
        let ink: Vec<(usize, usize)> =
            (0..1600).filter(|i| rgb[i * 3] == 0).map(|i| (i % 40, i / 40)).collect();
        // The letter's stem runs horizontally, left of the anchor, above it.
        assert!(ink.iter().all(|&(x, y)| x < 20 && y < 20), "{ink:?}");
        assert!(ink.iter().filter(|&&(_, y)| y == 17).count() >= 5);
    }
}
