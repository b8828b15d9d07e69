//! Text: DejaVu Sans, embedded in the binary and registered with plotters' ab_glyph renderer, so
//! no system font is ever needed; text widths measured with that same font, so layouts fit the
//! PNG exactly (an SVG viewer draws with its own sans-serif, which is rarely wider than DejaVu).

use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::drawing::DrawingArea;
use plotters::element::Text;
use plotters::prelude::DrawingBackend;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{
    register_font, Color, FontDesc, FontFamily, FontStyle, FontTransform, RGBColor, TextStyle,
};

use super::render::{DrawResult, Target};
use crate::{Error, Result};

/// DejaVu Sans 2.37 (Bitstream Vera licence, beside it as `LICENSE-DejaVu.txt`).
static DEJAVU_SANS: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Font size (plotters' size: ascent to descent, in pixels) of labels, ticks and legends.
pub(crate) const TEXT: f64 = 15.0;
/// Font size of chart titles.
pub(crate) const TITLE: f64 = 18.0;
/// Font size of heat-map annotations too long for [`TEXT`].
pub(crate) const SMALL: f64 = 11.0;

/// Height of capitals and digits as a share of the font size: DejaVu's cap height is 0.729 em,
/// and ab_glyph scales a font so that ascent minus descent (1.164 em) is the size.
pub(crate) const CAP: f64 = 0.626;
/// Depth of descenders (g, p, y) as a share of the font size (0.236 em).
pub(crate) const DESCENT: f64 = 0.203;

/// Registers the embedded font under plotters' `sans-serif` family (once). The SVG names that
/// family too, which is what makes viewers without DejaVu fall back to a sans-serif of their own.
pub(crate) fn register() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    if *REGISTERED.get_or_init(|| register_font("sans-serif", FontStyle::Normal, DEJAVU_SANS).is_ok()) {
        Ok(())
    } else {
        Err(Error::Chart {
            chart: "every chart".into(),
            message: "the embedded font does not parse; restore assets/fonts/DejaVuSans.ttf and rebuild"
                .into(),
        })
    }
}

fn font(size: f64) -> FontDesc<'static> {
    FontDesc::new(FontFamily::SansSerif, size, FontStyle::Normal)
}

/// Text of `size` (backend pixels) in `color`, for plotters' own labels.
pub(crate) fn style(size: f64, color: RGBColor) -> TextStyle<'static> {
    TextStyle { font: font(size), color: color.to_backend_color(), pos: Pos::default() }
}

/// The width of `text` at font `size`, in pixels.
pub(crate) fn width(text: &str, size: f64) -> f64 {
    // plotters rounds the width down to whole pixels: measure 16 times larger to keep fractions.
    // Without the font (only before `register` succeeds), a generous estimate.
    match font(size * 16.0).box_size(text) {
        Ok((w, _)) => w as f64 / 16.0,
        Err(_) => text.chars().count() as f64 * size * 0.6,
    }
}

/// The widest of `labels` at font `size`.
pub(crate) fn widest<S: AsRef<str>>(labels: &[S], size: f64) -> f64 {
    labels.iter().map(|l| width(l.as_ref(), size)).fold(0.0, f64::max)
}

/// `text` shortened with a trailing `…` so that it is at most `max_w` pixels wide at `size`;
/// empty when not even one character and the ellipsis fit.
pub(crate) fn fit(text: &str, size: f64, max_w: f64) -> String {
    if width(text, size) <= max_w {
        return text.to_string();
    }
    let chars: Vec<char> = text.chars().collect();
    let cut = |n: usize| format!("{}…", chars[..n].iter().collect::<String>().trim_end());
    // The longest prefix that fits, by bisection: widths grow with the prefix.
    let (mut lo, mut hi) = (0, chars.len());
    while lo < hi {
        let mid = (lo + hi).div_ceil(2);
        if width(&cut(mid), size) <= max_w {
            lo = mid;
        } else {
            hi = mid - 1;
        }
    }
    if lo == 0 {
        String::new()
    } else {
        cut(lo)
    }
}

/// `text` broken at spaces onto at most `max_lines` lines, each at most `max_w` pixels wide at
/// `size`; what does not fit on the last line is cut with `…`.
pub(crate) fn wrap(text: &str, size: f64, max_w: f64, max_lines: usize) -> Vec<String> {
    let mut lines = Vec::new();
    let mut rest = text.trim();
    while lines.len() + 1 < max_lines && width(rest, size) > max_w {
        // The longest run of whole words that fits (widths grow with the prefix).
        let cut = rest
            .char_indices()
            .filter(|&(_, c)| c == ' ')
            .map(|(i, _)| i)
            .take_while(|&i| width(rest[..i].trim_end(), size) <= max_w)
            .last();
        let Some(i) = cut else { break };
        lines.push(rest[..i].trim_end().to_string());
        rest = rest[i..].trim_start();
    }
    lines.push(fit(rest, size, max_w));
    lines
}

/// One line of text placed by its baseline, the way a layout thinks of text.
#[derive(Clone)]
pub(crate) struct Label {
    pub text: String,
    /// The anchor: `x` along the text (see `h`), `y` the baseline. For `up` text, which reads
    /// bottom to top, `x` is the baseline and `y` the position along the text.
    pub at: (f64, f64),
    pub size: f64,
    pub h: HPos,
    pub color: RGBColor,
    pub up: bool,
}

impl std::fmt::Debug for Label {
    // By hand: plotters' `HPos` has no `Debug`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let h = match self.h {
            HPos::Left => "left",
            HPos::Center => "center",
            HPos::Right => "right",
        };
        write!(
            f,
            "Label({:?} at {:?}, size {}, {h}{})",
            self.text,
            self.at,
            self.size,
            if self.up { ", up" } else { "" }
        )
    }
}

impl Label {
    /// Text of size [`TEXT`] in `color`, anchored by `h` at `x` with its baseline at `y`.
    pub fn new(text: impl Into<String>, at: (f64, f64), h: HPos, color: RGBColor) -> Label {
        Label { text: text.into(), at, size: TEXT, h, color, up: false }
    }

    /// The label at font `size` instead of [`TEXT`].
    pub fn size(mut self, size: f64) -> Label {
        self.size = size;
        self
    }

    /// The text turned a quarter counter-clockwise, reading bottom to top.
    pub fn up(mut self) -> Label {
        self.up = true;
        self
    }

    /// Draws the label into `root` (nothing when its text is empty).
    pub fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, t: Target) -> DrawResult<DB> {
        if self.text.is_empty() {
            return Ok(());
        }
        // plotters anchors text by its top, which each backend puts at a different height above
        // the baseline: ab_glyph puts the baseline half the size below it, SVG (dy="0.76em" with
        // font-size size/1.24) 0.61 of the size. Undo that, so both agree with the layout.
        let drop = if t.svg { 0.76 / 1.24 } else { 0.5 } * self.size;
        let (x, y) = self.at;
        let (pos, transform) = if self.up {
            ((x - drop, y), FontTransform::Rotate270)
        } else {
            ((x, y - drop), FontTransform::None)
        };
        let style = TextStyle {
            font: font(self.size * t.k).transform(transform),
            color: self.color.to_backend_color(),
            pos: Pos::new(self.h, VPos::Top),
        };
        root.draw(&Text::new(self.text.as_str(), t.at(pos), style))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn report_fit_truncates_with_ellipsis() {
        register().unwrap();
        assert_eq!(fit("hello", TEXT, 100.0), "hello");
        let cut = fit("hello world, and more", TEXT, 60.0);
        assert!(cut.ends_with('…') && cut.len() > 3, "{cut}");
        assert!(width(&cut, TEXT) <= 60.0);
        assert_eq!(fit("hello", TEXT, 5.0), "");
    }

    #[test]
    fn report_wrap_breaks_at_spaces_then_cuts() {
        register().unwrap();
        let name = "case 1, no_epsilon=false, adaptive_alpha=null";
        let w = width("case 1, no_epsilon=false,", TEXT) + 1.0;
        assert_eq!(wrap(name, TEXT, w, 2), ["case 1, no_epsilon=false,", "adaptive_alpha=null"]);
        assert_eq!(wrap("short", TEXT, w, 2), ["short"]);
        let cut = wrap(&name.repeat(3), TEXT, w, 2);
        assert_eq!(cut.len(), 2);
        assert!(cut[1].ends_with('…') && width(&cut[1], TEXT) <= w, "{cut:?}");
        // One line allowed: the same as cutting.
        assert_eq!(wrap(name, TEXT, w, 1), [fit(name, TEXT, w)]);
    }

    #[test]
    fn report_widths_come_from_the_font() {
        register().unwrap();
        // Proportional: an i is narrower than an m, and twice the size is twice as wide.
        assert!(width("iiii", TEXT) < width("mmmm", TEXT) / 2.0);
        let (a, b) = (width("Steps per episode", 10.0), width("Steps per episode", 20.0));
        assert!((b - 2.0 * a).abs() < 0.5, "{a} {b}");
    }
}
