//! Contact sheets (a grid of labelled frames, like the paper's framed sequences) and atomic PNG writing.

use std::path::Path;

use image::{ImageEncoder, Rgba, RgbaImage};

use crate::error::RenderError;
use crate::font::{draw_text, text_height, text_width};

/// Sheet background colour (white, as a printed figure).
pub const SHEET_BACKGROUND: [u8; 4] = [255, 255, 255, 255];
/// Frame border colour.
pub const SHEET_BORDER: [u8; 4] = [60, 60, 60, 255];
/// Gap between cells and around the sheet, in pixels.
pub const SHEET_GAP: u32 = 8;

/// The layout of a contact sheet with `count` cells of `cell_w × cell_h` in `columns` columns: the sheet's
/// size and each cell's frame origin. A cell is the frame with a 1-pixel border and its label strip below.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SheetLayout {
    /// Sheet width and height in pixels.
    pub size: (u32, u32),
    /// Top-left pixel of each frame (inside its border), in frame order: row-major, left to right.
    pub origins: Vec<(u32, u32)>,
    /// Height of the label strip under each frame.
    pub label_height: u32,
    /// Font scale of the labels.
    pub scale: u32,
}

/// Lays out `count` frames of `cell_w × cell_h` in `columns` columns (clamped to `1..=count`): gap
/// [`SHEET_GAP`] around and between cells, a 1-pixel border around each frame, a label strip of
/// `7·scale + 2·gap` under it with `scale = max(1, round(cell_h / 240))`.
pub fn sheet_layout(count: usize, columns: usize, cell_w: u32, cell_h: u32) -> SheetLayout {
    let columns = columns.clamp(1, count.max(1));
    let rows = count.div_ceil(columns).max(1);
    let scale = ((f64::from(cell_h) / 240.0).round() as u32).max(1);
    let label_height = text_height(scale) + 2 * SHEET_GAP;
    let step_x = cell_w + 2 + SHEET_GAP;
    let step_y = cell_h + 2 + label_height;
    let size = (SHEET_GAP + columns as u32 * step_x, SHEET_GAP + rows as u32 * step_y);
    let origins = (0..count)
        .map(|i| {
            let (r, c) = ((i / columns) as u32, (i % columns) as u32);
            (SHEET_GAP + c * step_x + 1, SHEET_GAP + r * step_y + 1)
        })
        .collect();
    SheetLayout { size, origins, label_height, scale }
}

/// A contact sheet: `frames` in a grid of `columns` columns (clamped to `1..=frames.len()`), each framed by a
/// thin border with its label (e.g. `t = 0.25`) centred below, on white; laid out by [`sheet_layout`] with the
/// largest frame size as the cell size (smaller frames sit at their cell's top-left). No frames give a
/// 1×1 white image.
pub fn contact_sheet(frames: &[(RgbaImage, String)], columns: usize) -> RgbaImage {
    if frames.is_empty() {
        return RgbaImage::from_pixel(1, 1, Rgba(SHEET_BACKGROUND));
    }
    let cell_w = frames.iter().map(|(f, _)| f.width()).max().unwrap_or(1);
    let cell_h = frames.iter().map(|(f, _)| f.height()).max().unwrap_or(1);
    let layout = sheet_layout(frames.len(), columns, cell_w, cell_h);
    let mut sheet = RgbaImage::from_pixel(layout.size.0, layout.size.1, Rgba(SHEET_BACKGROUND));
    for ((frame, label), &(x0, y0)) in frames.iter().zip(&layout.origins) {
        for x in x0 - 1..=x0 + frame.width() {
            sheet.put_pixel(x, y0 - 1, Rgba(SHEET_BORDER));
            sheet.put_pixel(x, y0 + frame.height(), Rgba(SHEET_BORDER));
        }
        for y in y0 - 1..=y0 + frame.height() {
            sheet.put_pixel(x0 - 1, y, Rgba(SHEET_BORDER));
            sheet.put_pixel(x0 + frame.width(), y, Rgba(SHEET_BORDER));
        }
        for (x, y, p) in frame.enumerate_pixels() {
            // Frames are composited over white so that a transparent background prints as white.
            let a = u32::from(p[3]);
            let over = |c: u8| ((u32::from(c) * a + 255 * (255 - a) + 127) / 255) as u8;
            sheet.put_pixel(x0 + x, y0 + y, Rgba([over(p[0]), over(p[1]), over(p[2]), 255]));
        }
        let tw = text_width(label, layout.scale);
        let tx = i64::from(x0) + (i64::from(frame.width()) - i64::from(tw)) / 2;
        let ty = i64::from(y0 + frame.height() + 1 + SHEET_GAP);
        draw_text(&mut sheet, tx, ty, label, layout.scale, [20, 20, 20, 255]);
    }
    sheet
}

/// Writes `image` as a PNG atomically (a temporary file in the same folder, then a rename, through
/// [`burgeon_mesh::io::write_atomic`]): an existing file is replaced whole or left as it was.
///
/// # Errors
/// [`RenderError::Write`] naming the file when encoding, writing or renaming fails.
pub fn write_png(path: &Path, image: &RgbaImage) -> Result<(), RenderError> {
    burgeon_mesh::io::write_atomic(path, |w| {
        image::codecs::png::PngEncoder::new(w)
            .write_image(image.as_raw(), image.width(), image.height(), image::ExtendedColorType::Rgba8)
            .map_err(std::io::Error::other)
    })
    .map_err(|e| RenderError::Write {
        path: path.to_path_buf(),
        message: std::error::Error::source(&e).map_or_else(|| e.to_string(), |s| s.to_string()),
    })
}
