//! Rendered images: the linear float image every metric reads, its 8-bit
//! gray PNG, and the paper's RMS metric (§5.1).

use std::path::Path;

use crate::error::Error;
use crate::integral::to_u8;

/// A rendered image: pixel intensities I on the 0..255 scale, row-major,
/// row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct FloatImage {
    pub width: u32,
    pub height: u32,
    pub data: Vec<f32>,
}

impl FloatImage {
    /// The 8-bit gray image: round(clamp(I, 0, 255)).
    pub fn to_u8(&self) -> Vec<u8> {
        self.data.iter().map(|&v| to_u8(v as f64)).collect()
    }

    pub fn save_png(&self, path: &Path) -> Result<(), Error> {
        save_gray_png(path, self.width, self.height, &self.to_u8())
    }
}

/// Writes 8-bit gray pixels as PNG.
pub fn save_gray_png(path: &Path, width: u32, height: u32, pixels: &[u8]) -> Result<(), Error> {
    let img =
        image::GrayImage::from_raw(width, height, pixels.to_vec()).ok_or_else(|| Error::Image {
            path: path.to_path_buf(),
            msg: format!(
                "{} pixels do not make a {width}x{height} image",
                pixels.len()
            ),
        })?;
    img.save_with_format(path, image::ImageFormat::Png)
        .map_err(|e| Error::Image {
            path: path.to_path_buf(),
            msg: e.to_string(),
        })
}

/// Reads a PNG as 8-bit gray (colour images are converted by luma).
pub fn load_gray_png(path: &Path) -> Result<(u32, u32, Vec<u8>), Error> {
    let img = image::open(path).map_err(|e| Error::Image {
        path: path.to_path_buf(),
        msg: e.to_string(),
    })?;
    let g = img.to_luma8();
    Ok((g.width(), g.height(), g.into_raw()))
}

/// RMS of pixel differences (Sano et al. §5.1): sqrt(1/N sum (I_ref - I)^2)
/// over 8-bit intensities. `None` if the sizes differ or are empty.
pub fn rms_u8(a: &[u8], b: &[u8]) -> Option<f64> {
    if a.len() != b.len() || a.is_empty() {
        return None;
    }
    let s: f64 = a
        .iter()
        .zip(b)
        .map(|(&x, &y)| (x as f64 - y as f64).powi(2))
        .sum();
    Some((s / a.len() as f64).sqrt())
}

/// Largest absolute 8-bit difference.
pub fn max_diff_u8(a: &[u8], b: &[u8]) -> u8 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| x.abs_diff(y))
        .max()
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rms_matches_definition() {
        let a = [10u8, 20, 30, 40];
        let b = [10u8, 22, 27, 40];
        let want = ((0.0 + 4.0 + 9.0 + 0.0) / 4.0f64).sqrt();
        assert!((rms_u8(&a, &b).unwrap() - want).abs() < 1e-15);
        assert_eq!(rms_u8(&a, &a), Some(0.0));
        assert_eq!(rms_u8(&a, &b[..3]), None);
        assert_eq!(max_diff_u8(&a, &b), 3);
    }
}
