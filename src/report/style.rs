//! Colours the charts share: ink, axes, grid, the series palette and the heat-map colour map.

use plotters::style::RGBColor;

pub(crate) const INK: RGBColor = RGBColor(0x22, 0x22, 0x22);
pub(crate) const AXIS: RGBColor = RGBColor(0x44, 0x44, 0x44);
pub(crate) const GRID: RGBColor = RGBColor(0xe4, 0xe4, 0xe4);
/// Grid lines between labelled ticks (a log axis's 2, 3, ... 9).
pub(crate) const GRID_MINOR: RGBColor = RGBColor(0xf2, 0xf2, 0xf2);
pub(crate) const WHITE: RGBColor = RGBColor(0xff, 0xff, 0xff);
/// A heat-map cell without a value.
pub(crate) const MISSING: RGBColor = RGBColor(0xd4, 0xd4, 0xd4);
pub(crate) const MISSING_INK: RGBColor = RGBColor(0x55, 0x55, 0x55);
pub(crate) const LEGEND_BORDER: RGBColor = RGBColor(0xb0, 0xb0, 0xb0);

/// The Okabe-Ito palette, ordered so the first colours are the most distinct on white (yellow,
/// hard to see as a thin line, comes last). Series beyond eight reuse it, dashed.
pub(crate) const PALETTE: [RGBColor; 8] = [
    RGBColor(0x00, 0x72, 0xB2), // blue
    RGBColor(0xD5, 0x5E, 0x00), // vermillion
    RGBColor(0x00, 0x9E, 0x73), // bluish green
    RGBColor(0xCC, 0x79, 0xA7), // reddish purple
    RGBColor(0xE6, 0x9F, 0x00), // orange
    RGBColor(0x56, 0xB4, 0xE9), // sky blue
    RGBColor(0x00, 0x00, 0x00), // black
    RGBColor(0xF0, 0xE4, 0x42), // yellow
];

/// The colour of series `i` when it has none of its own, and whether it is dashed to tell it
/// from an earlier series of the same colour.
pub(crate) fn series_style(i: usize, color: Option<RGBColor>) -> (RGBColor, bool) {
    (color.unwrap_or(PALETTE[i % PALETTE.len()]), i >= PALETTE.len() && color.is_none())
}

/// Viridis (matplotlib's perceptually uniform, colour-blind-safe map), sampled at eleven stops.
const VIRIDIS: [RGBColor; 11] = [
    RGBColor(0x44, 0x01, 0x54),
    RGBColor(0x48, 0x24, 0x75),
    RGBColor(0x41, 0x44, 0x87),
    RGBColor(0x35, 0x5f, 0x8d),
    RGBColor(0x2a, 0x78, 0x8e),
    RGBColor(0x21, 0x91, 0x8c),
    RGBColor(0x22, 0xa8, 0x84),
    RGBColor(0x44, 0xbf, 0x70),
    RGBColor(0x7a, 0xd1, 0x51),
    RGBColor(0xbd, 0xdf, 0x26),
    RGBColor(0xfd, 0xe7, 0x25),
];

/// The colour at `t` in 0..=1 (clamped; NaN gives the middle) of the viridis map.
pub(crate) fn viridis(t: f64) -> RGBColor {
    let t = if t.is_nan() { 0.5 } else { t.clamp(0.0, 1.0) };
    let pos = t * (VIRIDIS.len() - 1) as f64;
    let i = (pos.floor() as usize).min(VIRIDIS.len() - 2);
    let f = pos - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Text colour that reads on `background` (perceived brightness by ITU-R BT.601 weights).
pub(crate) fn contrast(background: RGBColor) -> RGBColor {
    let RGBColor(r, g, b) = background;
    if 0.299 * r as f64 + 0.587 * g as f64 + 0.114 * b as f64 > 140.0 {
        INK
    } else {
        WHITE
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn report_auto_dash_after_palette() {
        assert_eq!(series_style(0, None), (PALETTE[0], false));
        assert_eq!(series_style(8, None), (PALETTE[0], true));
        assert_eq!(series_style(8, Some(RGBColor(1, 2, 3))), (RGBColor(1, 2, 3), false));
    }

    #[test]
    fn report_viridis_ends_and_contrast() {
        assert_eq!(viridis(0.0), VIRIDIS[0]);
        assert_eq!(viridis(2.0), VIRIDIS[10]);
        assert_eq!(viridis(f64::NAN), VIRIDIS[5]);
        assert_eq!(contrast(VIRIDIS[0]), WHITE);
        assert_eq!(contrast(VIRIDIS[10]), INK);
    }
}
