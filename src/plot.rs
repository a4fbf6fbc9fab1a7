//! Just enough raster drawing for the experiment's figures: log-log line
//! plots (the paper's Figs. 5-6) and labelled image grids (Figs. 3-4), on an
//! `image::RgbImage`, with text from the DejaVu Sans Mono font shipped in
//! `assets/` (Bitstream Vera license, beside it).
//!
//! Hand-rolled rather than a plotting crate: the figures need a dozen
//! primitives, and the usual crates pull in system font libraries that a
//! headless CI machine does not have.

use ab_glyph::{point, Font, FontRef, PxScale, ScaleFont};
use image::{Rgb, RgbImage};

static FONT: &[u8] = include_bytes!("../assets/DejaVuSansMono.ttf");

pub const BLACK: Rgb<u8> = Rgb([0, 0, 0]);
pub const WHITE: Rgb<u8> = Rgb([255, 255, 255]);
pub const GRAY: Rgb<u8> = Rgb([200, 200, 200]);
/// Series colours (colour-blind friendly: Okabe & Ito 2008).
pub const PALETTE: [Rgb<u8>; 6] = [
    Rgb([0, 114, 178]),
    Rgb([213, 94, 0]),
    Rgb([0, 158, 115]),
    Rgb([204, 121, 167]),
    Rgb([230, 159, 0]),
    Rgb([86, 180, 233]),
];

/// Draws `text` with its top-left corner at (x, y), `size` pixels high.
pub fn text(img: &mut RgbImage, x: i32, y: i32, s: &str, size: f32, color: Rgb<u8>) {
    let Ok(font) = FontRef::try_from_slice(FONT) else {
        return;
    };
    let scaled = font.as_scaled(PxScale::from(size));
    let mut caret = x as f32;
    for c in s.chars() {
        let g = scaled.scaled_glyph(c);
        let adv = scaled.h_advance(g.id);
        let g = ab_glyph::Glyph {
            position: point(caret, y as f32 + scaled.ascent()),
            ..g
        };
        if let Some(outline) = font.outline_glyph(g) {
            let b = outline.px_bounds();
            outline.draw(|gx, gy, cov| {
                let (px, py) = (b.min.x as i32 + gx as i32, b.min.y as i32 + gy as i32);
                if px >= 0 && py >= 0 && (px as u32) < img.width() && (py as u32) < img.height() {
                    let dst = img.get_pixel_mut(px as u32, py as u32);
                    for k in 0..3 {
                        dst[k] =
                            (dst[k] as f32 * (1.0 - cov) + color[k] as f32 * cov).round() as u8;
                    }
                }
            });
        }
        caret += adv;
    }
}

/// Width in pixels of `s` at `size`.
pub fn text_width(s: &str, size: f32) -> f32 {
    let Ok(font) = FontRef::try_from_slice(FONT) else {
        return 0.0;
    };
    let scaled = font.as_scaled(PxScale::from(size));
    s.chars().map(|c| scaled.h_advance(font.glyph_id(c))).sum()
}

fn put(img: &mut RgbImage, x: i32, y: i32, c: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

/// A line `width` pixels wide (Bresenham, thickened with a square brush).
pub fn line(
    img: &mut RgbImage,
    (x0, y0): (i32, i32),
    (x1, y1): (i32, i32),
    width: i32,
    c: Rgb<u8>,
) {
    let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
    let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
    let (mut x, mut y, mut err) = (x0, y0, dx + dy);
    let r = width / 2;
    loop {
        for oy in -r..=r {
            for ox in -r..=r {
                put(img, x + ox, y + oy, c);
            }
        }
        if x == x1 && y == y1 {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
}

/// A filled square marker of half-size `r`.
pub fn marker(img: &mut RgbImage, (x, y): (i32, i32), r: i32, c: Rgb<u8>) {
    for oy in -r..=r {
        for ox in -r..=r {
            put(img, x + ox, y + oy, c);
        }
    }
}

/// One curve of a plot.
pub struct Series {
    pub name: String,
    /// (x, y) points, drawn in order; non-positive or non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
}

/// Decades covering [lo, hi] (lo, hi > 0).
fn decades(lo: f64, hi: f64) -> (f64, f64) {
    (
        lo.log10().floor(),
        hi.log10().ceil().max(lo.log10().floor() + 1.0),
    )
}

fn tick_label(e: f64) -> String {
    let v = 10f64.powf(e);
    if (-3.0..=4.0).contains(&e) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("1e{e:.0}")
    }
}

/// A log-log line plot, `width x height` pixels, with title, axis labels,
/// decade grid lines and a legend.
pub fn loglog(
    width: u32,
    height: u32,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
) -> RgbImage {
    let mut img = RgbImage::from_pixel(width, height, WHITE);
    let pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .filter(|&(x, y)| x > 0.0 && y > 0.0 && x.is_finite() && y.is_finite())
        .collect();
    let (l, r, t, b) = (70i32, width as i32 - 20, 40i32, height as i32 - 60);
    text(&mut img, l, 10, title, 18.0, BLACK);
    if pts.is_empty() || r <= l || b <= t {
        return img;
    }
    let fold = |f: fn(f64, f64) -> f64, init: f64, sel: fn(&(f64, f64)) -> f64| {
        pts.iter().map(sel).fold(init, f)
    };
    let (x0, x1) = decades(
        fold(f64::min, f64::INFINITY, |p| p.0),
        fold(f64::max, 0.0, |p| p.0),
    );
    let (y0, y1) = decades(
        fold(f64::min, f64::INFINITY, |p| p.1),
        fold(f64::max, 0.0, |p| p.1),
    );
    let map = |x: f64, y: f64| {
        let fx = (x.log10() - x0) / (x1 - x0);
        let fy = (y.log10() - y0) / (y1 - y0);
        (
            (l as f64 + fx * (r - l) as f64).round() as i32,
            (b as f64 - fy * (b - t) as f64).round() as i32,
        )
    };
    for e in (x0 as i32)..=(x1 as i32) {
        let (px, _) = map(10f64.powi(e), 10f64.powf(y0));
        line(&mut img, (px, t), (px, b), 1, GRAY);
        let lab = tick_label(e as f64);
        text(
            &mut img,
            px - (text_width(&lab, 13.0) / 2.0) as i32,
            b + 6,
            &lab,
            13.0,
            BLACK,
        );
    }
    for e in (y0 as i32)..=(y1 as i32) {
        let (_, py) = map(10f64.powf(x0), 10f64.powi(e));
        line(&mut img, (l, py), (r, py), 1, GRAY);
        let lab = tick_label(e as f64);
        text(
            &mut img,
            l - 8 - text_width(&lab, 13.0) as i32,
            py - 8,
            &lab,
            13.0,
            BLACK,
        );
    }
    line(&mut img, (l, t), (l, b), 1, BLACK);
    line(&mut img, (l, b), (r, b), 1, BLACK);
    text(
        &mut img,
        (l + r) / 2 - (text_width(xlabel, 14.0) / 2.0) as i32,
        b + 26,
        xlabel,
        14.0,
        BLACK,
    );
    text(&mut img, 6, t - 22, ylabel, 14.0, BLACK);
    for (k, s) in series.iter().enumerate() {
        let c = PALETTE[k % PALETTE.len()];
        let p: Vec<(i32, i32)> = s
            .points
            .iter()
            .filter(|&&(x, y)| x > 0.0 && y > 0.0 && x.is_finite() && y.is_finite())
            .map(|&(x, y)| map(x, y))
            .collect();
        for w in p.windows(2) {
            line(&mut img, w[0], w[1], 2, c);
        }
        for &q in &p {
            marker(&mut img, q, 3, c);
        }
        let ly = t + 8 + 18 * k as i32;
        line(&mut img, (r - 190, ly + 7), (r - 165, ly + 7), 2, c);
        text(&mut img, r - 160, ly, &s.name, 13.0, BLACK);
    }
    img
}

/// Gray images laid out in a grid of `cols` columns with a label under each.
pub fn grid(images: &[(String, &image::GrayImage)], cols: u32) -> RgbImage {
    let (cw, ch) = images
        .first()
        .map(|(_, i)| (i.width(), i.height()))
        .unwrap_or((1, 1));
    let cols = cols.max(1);
    let rows = (images.len() as u32).div_ceil(cols).max(1);
    let (pad, label_h) = (8u32, 24u32);
    let w = cols * (cw + pad) + pad;
    let h = rows * (ch + label_h + pad) + pad;
    let mut img = RgbImage::from_pixel(w, h, WHITE);
    for (k, (label, g)) in images.iter().enumerate() {
        let (cx, cy) = (k as u32 % cols, k as u32 / cols);
        let (ox, oy) = (pad + cx * (cw + pad), pad + cy * (ch + label_h + pad));
        for (x, y, p) in g.enumerate_pixels() {
            if x < cw && y < ch {
                img.put_pixel(ox + x, oy + y, Rgb([p[0], p[0], p[0]]));
            }
        }
        // Shrink the label to fit its cell (down to 8 px).
        let size = (14.0 * cw as f32 / text_width(label, 14.0).max(1.0)).clamp(8.0, 14.0);
        text(
            &mut img,
            ox as i32,
            (oy + ch + 4) as i32,
            label,
            size,
            BLACK,
        );
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_marks_pixels_and_plots_have_their_size() {
        let mut img = RgbImage::from_pixel(80, 30, WHITE);
        text(&mut img, 2, 2, "RMS 1.0", 16.0, BLACK);
        assert!(img.pixels().any(|p| p[0] < 128), "text drew nothing");
        assert!(text_width("abc", 16.0) > 10.0);
        let s = Series {
            name: "a".into(),
            points: vec![(1.0, 10.0), (100.0, 0.1)],
        };
        let p = loglog(400, 300, "t", "x", "y", &[s]);
        assert_eq!((p.width(), p.height()), (400, 300));
        assert!(p.pixels().any(|q| *q == PALETTE[0]), "series not drawn");
    }
}
