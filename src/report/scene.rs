//! The display list every chart is laid out into once, and the two backends read: a flat list of
//! primitives in pixel coordinates (origin top left, y down). Keeping the list dumb (no clipping,
//! no transforms beyond a quarter turn of text) is what lets the SVG and the PNG agree.

use super::font;

/// An opaque sRGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    /// The colour written as `0xRRGGBB`.
    pub const fn hex(v: u32) -> Self {
        Rgb((v >> 16) as u8, (v >> 8) as u8, v as u8)
    }

    /// `#rrggbb`, as SVG writes it.
    pub fn css(self) -> String {
        format!("#{:02x}{:02x}{:02x}", self.0, self.1, self.2)
    }

    /// Perceived brightness in 0..=255 (ITU-R BT.601 weights), used to pick readable text.
    pub fn brightness(self) -> f64 {
        0.299 * self.0 as f64 + 0.587 * self.1 as f64 + 0.114 * self.2 as f64
    }
}

/// The Okabe-Ito palette, ordered so the first colours are the most distinct on white (yellow,
/// hard to see as a thin line, comes last). Series beyond eight reuse it, dashed.
pub const PALETTE: [Rgb; 8] = [
    Rgb::hex(0x0072B2), // blue
    Rgb::hex(0xD55E00), // vermillion
    Rgb::hex(0x009E73), // bluish green
    Rgb::hex(0xCC79A7), // reddish purple
    Rgb::hex(0xE69F00), // orange
    Rgb::hex(0x56B4E9), // sky blue
    Rgb::hex(0x000000), // black
    Rgb::hex(0xF0E442), // yellow
];

/// Where a text's anchor point sits along the text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Anchor {
    Start,
    Middle,
    End,
}

/// One drawing primitive. Coordinates are pixels; a 1-pixel line is crisp when it lies on a
/// half-pixel (x.5), a 2-pixel line when it lies on a whole one.
#[derive(Debug, Clone, PartialEq)]
pub enum Prim {
    /// A filled axis-aligned rectangle; `alpha` 255 is opaque.
    Rect { x: f64, y: f64, w: f64, h: f64, fill: Rgb, alpha: u8 },
    /// A stroked open polyline (close it by repeating the first point). `dash` is the length of
    /// both the dashes and the gaps, when dashed.
    Polyline { points: Vec<(f64, f64)>, color: Rgb, width: f64, dash: Option<f64> },
    /// A filled polygon (even-odd rule); `alpha` 255 is opaque.
    Polygon { points: Vec<(f64, f64)>, fill: Rgb, alpha: u8 },
    /// A filled disc, the marker of a data point.
    Circle { cx: f64, cy: f64, r: f64, fill: Rgb },
    /// A single line of text; `y` is the baseline (or, rotated, the baseline's x after a quarter
    /// turn counter-clockwise about the anchor, so the text reads bottom to top). `scale` is the
    /// bitmap font's pixel size: 2 gives 14-pixel capitals.
    Text { x: f64, y: f64, text: String, scale: u32, color: Rgb, anchor: Anchor, rotated: bool, bold: bool },
    /// Opens a named group (`<g class="...">` in SVG; nothing in the raster).
    Group(String),
    /// Closes the innermost group.
    EndGroup,
}

/// A laid-out chart: its size and what to draw, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub width: u32,
    pub height: u32,
    pub items: Vec<Prim>,
}

impl Scene {
    /// An empty scene of the given size (nothing drawn, not even the background).
    pub fn new(width: u32, height: u32) -> Self {
        Scene { width, height, items: Vec::new() }
    }

    pub(crate) fn push(&mut self, p: Prim) {
        self.items.push(p);
    }

    pub(crate) fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, fill: Rgb) {
        self.push(Prim::Rect { x, y, w, h, fill, alpha: 255 });
    }

    pub(crate) fn line(&mut self, points: Vec<(f64, f64)>, color: Rgb, width: f64) {
        self.push(Prim::Polyline { points, color, width, dash: None });
    }

    pub(crate) fn text(&mut self, x: f64, y: f64, text: impl Into<String>, anchor: Anchor, color: Rgb) {
        let text = text.into();
        if !text.is_empty() {
            self.push(Prim::Text { x, y, text, scale: 2, color, anchor, rotated: false, bold: false });
        }
    }

    pub(crate) fn group(&mut self, class: impl Into<String>) {
        self.push(Prim::Group(class.into()));
    }

    pub(crate) fn end_group(&mut self) {
        self.push(Prim::EndGroup);
    }
}

/// The width `text` takes at font `scale`, in pixels (the same in SVG and PNG).
pub fn text_width(text: &str, scale: u32) -> f64 {
    (text.chars().count() as u32 * font::ADVANCE * scale) as f64
}

/// The height of capitals at font `scale`, in pixels.
pub fn cap_height(scale: u32) -> f64 {
    (font::ASCENT * scale) as f64
}

/// `text` shortened with a trailing `…` so that it is at most `max_w` pixels wide at `scale`;
/// empty when not even one character and the ellipsis fit.
pub fn fit_text(text: &str, scale: u32, max_w: f64) -> String {
    if text_width(text, scale) <= max_w {
        return text.to_string();
    }
    let adv = (font::ADVANCE * scale) as f64;
    let keep = ((max_w / adv).floor() as usize).saturating_sub(1);
    if keep == 0 {
        return String::new();
    }
    let mut s: String = text.chars().take(keep).collect::<String>().trim_end().to_string();
    s.push('…');
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn report_fit_text_truncates_with_ellipsis() {
        assert_eq!(fit_text("hello", 2, 60.0), "hello");
        assert_eq!(fit_text("hello world", 2, 60.0), "hell…");
        assert_eq!(text_width(&fit_text("hello world", 2, 60.0), 2), 60.0);
        assert_eq!(fit_text("hello", 2, 10.0), "");
    }

    #[test]
    fn report_rgb_hex_round_trips() {
        assert_eq!(Rgb::hex(0x0072B2).css(), "#0072b2");
    }
}
