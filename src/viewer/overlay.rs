//! The viewer's frame: the ray-cast image quantised exactly as the headless
//! PNG (`FloatImage::to_u8`), scaled to the window by pixel replication
//! when it was rendered smaller (progressive refinement), with the status
//! and help text drawn on a darkened panel in the top-left corner. Text is
//! rasterised with the font the experiment plots use (`plot::text`).

use image::{Rgb, RgbImage};

use crate::picture::FloatImage;
use crate::plot;

/// The controls, as shown by H (and in README.md).
pub const HELP: &[&str] = &[
    "drag: orbit   shift/right drag: pan   wheel: zoom",
    "F: fly mode (WASD move, E/Q up/down, drag: look)   R: reset",
    "1-6: from anterior, posterior, left, right, superior, inferior",
    "M: method   , .: step   [ ]: E_b or pixel budget   B: RRL bits",
    "E: per-pixel budget on/off (adaptive)   I: composite, MIP, MinIP, average",
    "Tab: next iso   up/down: value   left/right: opacity",
    "+/Ins: add iso   -/Del: remove iso   L / shift+L: add / remove light",
    "PgUp/PgDn: thickness   ctrl+arrows: light direction",
    "X Y Z: clip box low face in (shift: high face)   K: no clip",
    "T: next transfer function (the scene's, then the built-in presets)",
    "V: vsync   P: screenshot   C: save view   Esc: quit",
];

/// Text height in pixels.
pub const TEXT_SIZE: f32 = 14.0;

/// RGBA8 bytes of a `width x height` frame showing `image` (or a colour
/// render's `colour` intensities, on black as the gray image is) and
/// `lines`.
pub fn compose(
    image: &FloatImage,
    colour: Option<&[FloatImage; 3]>,
    width: u32,
    height: u32,
    lines: &[String],
) -> Vec<u8> {
    let planes: Vec<Vec<u8>> = match colour {
        Some(c) => c.iter().map(FloatImage::to_u8).collect(),
        None => vec![image.to_u8()],
    };
    let (iw, ih) = (image.width.max(1), image.height.max(1));
    let mut rgb = RgbImage::new(width, height);
    for y in 0..height {
        let sy = (u64::from(y) * u64::from(ih) / u64::from(height.max(1))) as u32;
        for x in 0..width {
            let sx = (u64::from(x) * u64::from(iw) / u64::from(width.max(1))) as u32;
            let i = (sy.min(ih - 1) * iw + sx.min(iw - 1)) as usize;
            let v = |c: usize| planes[c.min(planes.len() - 1)].get(i).copied().unwrap_or(0);
            rgb.put_pixel(x, y, Rgb([v(0), v(1), v(2)]));
        }
    }
    if !lines.is_empty() {
        let line_h = (TEXT_SIZE * 1.25).ceil() as u32;
        let panel_w = lines
            .iter()
            .map(|l| plot::text_width(l, TEXT_SIZE).ceil() as u32)
            .max()
            .unwrap_or(0)
            + 12;
        let panel_h = line_h * lines.len() as u32 + 8;
        for y in 0..panel_h.min(height) {
            for x in 0..panel_w.min(width) {
                let p = rgb.get_pixel_mut(x, y);
                for c in p.0.iter_mut() {
                    *c = (u16::from(*c) * 3 / 10) as u8;
                }
            }
        }
        for (i, l) in lines.iter().enumerate() {
            let y = 4 + i as u32 * line_h;
            plot::text(&mut rgb, 6, y as i32, l, TEXT_SIZE, Rgb([255, 230, 120]));
        }
    }
    let mut out = Vec::with_capacity(width as usize * height as usize * 4);
    for p in rgb.pixels() {
        out.extend_from_slice(&[p[0], p[1], p[2], 255]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_is_the_png_bytes_and_replicates_pixels() {
        let img = FloatImage {
            width: 2,
            height: 1,
            data: vec![10.4, 200.6],
        };
        let f = compose(&img, None, 2, 1, &[]);
        assert_eq!(f, vec![10, 10, 10, 255, 201, 201, 201, 255]);
        // Upscaled 2x: each source pixel covers a 2x2 block.
        let f = compose(&img, None, 4, 2, &[]);
        let px = |x: usize, y: usize| f[(y * 4 + x) * 4];
        assert_eq!([px(0, 0), px(1, 1), px(2, 0), px(3, 1)], [10, 10, 201, 201]);
    }

    #[test]
    fn text_darkens_a_panel_and_draws_glyphs() {
        let img = FloatImage {
            width: 64,
            height: 32,
            data: vec![128.0; 64 * 32],
        };
        let f = compose(&img, None, 64, 32, &["E_b 1".to_string()]);
        let r: Vec<u8> = f.chunks(4).map(|p| p[0]).collect();
        assert!(r.iter().any(|&v| v < 128), "panel darkened");
        assert!(r.iter().any(|&v| v > 200), "glyphs drawn");
        assert_eq!(r[r.len() - 1], 128, "outside the panel untouched");
    }
}
