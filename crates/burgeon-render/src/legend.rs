//! The colour-map legend, composited on the CPU after readback: a vertical colour bar (maximum at the top)
//! with the minimum, middle and maximum values written beside it and the quantity's name above.

use image::RgbaImage;

use crate::colormap::Palette;
use crate::font::{blend, draw_text, text_height, text_width};

/// Formats a legend value with about three significant digits: fixed notation for `10⁻³ ≤ |v| < 10⁴`
/// (trailing zeros removed), exponent notation (`1.23e-5`) otherwise, `0` for zero.
pub fn format_value(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return if v == 0.0 { "0".into() } else { format!("{v}") };
    }
    let a = v.abs();
    if (1e-3..1e4).contains(&a) {
        let decimals = (2 - a.log10().floor() as i32).clamp(0, 5) as usize;
        let s = format!("{v:.decimals$}");
        let s = if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s };
        if s == "-0" { "0".into() } else { s }
    } else {
        format!("{v:.2e}")
    }
}

/// Text colour that stands out on `background`: near-black on light, near-white on dark backgrounds (by
/// Rec. 709 luma of the sRGB values).
pub fn text_color(background: [u8; 4]) -> [u8; 4] {
    let [r, g, b, _] = background.map(f64::from);
    if 0.2126 * r + 0.7152 * g + 0.0722 * b > 140.0 { [20, 20, 20, 255] } else { [235, 235, 235, 255] }
}

/// The legend's rectangle `(x, y, width, height)` in pixels for an image of `width × height`, with the scale
/// of its text; see [`draw_legend`].
pub struct LegendLayout {
    /// Font scale (image pixels per font pixel): `max(1, round(height / 300))`.
    pub scale: u32,
    /// Colour bar rectangle: left, top, width, height.
    pub bar: (u32, u32, u32, u32),
    /// The whole legend panel: left, top, width, height.
    pub panel: (u32, u32, u32, u32),
}

/// Where [`draw_legend`] puts the legend for these labels in an image of `width × height`: at the right edge,
/// vertically centred, the bar half the image height.
pub fn layout(width: u32, height: u32, labels: &[String], title: Option<&str>) -> LegendLayout {
    let scale = ((f64::from(height) / 300.0).round() as u32).max(1);
    let margin = 6 * scale;
    let gap = 3 * scale;
    let bar_w = 5 * scale + 2;
    let bar_h = (height / 2).max(3 * text_height(scale));
    let label_w = labels.iter().map(|l| text_width(l, scale)).max().unwrap_or(0);
    let title_w = title.map_or(0, |t| text_width(t, scale));
    let body_w = bar_w + gap + 2 * scale + gap + label_w;
    let panel_w = body_w.max(title_w) + 2 * margin;
    let title_h = if title.is_some() { text_height(scale) + 2 * gap } else { 0 };
    let panel_h = bar_h + title_h + 2 * margin + text_height(scale);
    let panel_x = width.saturating_sub(panel_w + margin);
    let panel_y = height.saturating_sub(panel_h) / 2;
    let bar_x = panel_x + margin + (panel_w - 2 * margin - body_w.min(panel_w - 2 * margin)) / 2;
    let bar_y = panel_y + margin + title_h + text_height(scale) / 2;
    LegendLayout { scale, bar: (bar_x, bar_y, bar_w, bar_h), panel: (panel_x, panel_y, panel_w, panel_h) }
}

/// Draws a colour-bar legend for `palette` over `range` (minimum at the bottom, maximum at the top, the middle
/// value between) with `title` above it, at the right edge of `image` on a translucent panel of `background`.
pub fn draw_legend(
    image: &mut RgbaImage,
    palette: Palette,
    range: (f64, f64),
    title: Option<&str>,
    background: [u8; 4],
) {
    let (lo, hi) = range;
    let labels = [format_value(hi), format_value(0.5 * (lo + hi)), format_value(lo)];
    let l = layout(image.width(), image.height(), &labels, title);
    let ink = text_color(background);
    let (px, py, pw, ph) = l.panel;
    let panel = [background[0], background[1], background[2], 210];
    for y in py..py + ph {
        for x in px..px + pw {
            blend(image, i64::from(x), i64::from(y), panel);
        }
    }
    let s = l.scale;
    let (bx, by, bw, bh) = l.bar;
    if let Some(t) = title {
        let tw = text_width(t, s);
        let tx = (i64::from(px) + (i64::from(pw) - i64::from(tw)) / 2).max(0);
        draw_text(image, tx, i64::from(py + 6 * s), t, s, ink);
    }
    for y in 0..bh {
        let t = 1.0 - f64::from(y) / f64::from((bh - 1).max(1));
        let [r, g, b] = palette.sample_u8(t);
        for x in 0..bw {
            let edge = x == 0 || x + 1 == bw || y == 0 || y + 1 == bh;
            let c = if edge { ink } else { [r, g, b, 255] };
            blend(image, i64::from(bx + x), i64::from(by + y), c);
        }
    }
    for (k, label) in labels.iter().enumerate() {
        let ty = i64::from(by) + (i64::from(bh) - 1) * k as i64 / 2;
        for dx in 0..2 * s {
            for dy in 0..s.div_ceil(2).max(1) {
                blend(image, i64::from(bx + bw + dx), ty + i64::from(dy), ink);
            }
        }
        let lx = i64::from(bx + bw + 2 * s + 3 * s);
        draw_text(image, lx, ty - i64::from(text_height(s) / 2), label, s, ink);
    }
}
