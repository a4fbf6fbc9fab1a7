//! Rendered images: the linear float image every metric reads, its 8-bit
//! gray PNG and 16-bit gray PNG (`round(256 I)`, so comparisons resolve
//! 1/256 gray level), and the paper's RMS metric (§5.1).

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
        self.write_png(PngOut::File(path), false)
    }

    /// The 16-bit gray image: round(256 I), clamped to 0 ..= 65535 (so
    /// 65535 stands for I >= 255.998; a pixel of 255 is 65280).
    pub fn to_u16(&self) -> Vec<u16> {
        self.data
            .iter()
            .map(|&v| {
                let x = (f64::from(v) * 256.0).round();
                if x.is_nan() {
                    0
                } else {
                    x.clamp(0.0, 65535.0) as u16
                }
            })
            .collect()
    }

    /// Writes the 16-bit gray PNG of [`to_u16`](Self::to_u16).
    pub fn save_png16(&self, path: &Path) -> Result<(), Error> {
        self.write_png(PngOut::File(path), true)
    }

    /// The gray PNG of [`save_png`](Self::save_png) (or with `sixteen` of
    /// [`save_png16`](Self::save_png16)), to a file or to memory.
    pub fn write_png(&self, out: PngOut, sixteen: bool) -> Result<(), Error> {
        let (w, h) = (self.width, self.height);
        let label = out.label();
        let done = if sixteen {
            put_png::<image::Luma<u16>>(out, w, h, self.to_u16())
        } else {
            put_png::<image::Luma<u8>>(out, w, h, self.to_u8())
        };
        done.map_err(|msg| Error::Image { path: label, msg })
    }
}

/// Where a PNG goes: a file, or a buffer, which it replaces (the Python
/// package's `_repr_png_`). Both get the same bytes.
pub enum PngOut<'a> {
    File(&'a Path),
    Memory(&'a mut Vec<u8>),
}

impl PngOut<'_> {
    /// The path errors name (`<memory>` for a buffer).
    fn label(&self) -> std::path::PathBuf {
        match self {
            PngOut::File(p) => p.to_path_buf(),
            PngOut::Memory(_) => "<memory>".into(),
        }
    }
}

/// Writes a gray + alpha PNG with straight (not premultiplied) alpha:
/// alpha = 1 - transmittance, gray = intensity / alpha (0 where alpha is
/// 0), clamped. 8-bit: round(gray), round(255 alpha); `sixteen`: the
/// gray on `save_png16`'s scale, round(256 gray), and round(65535 alpha).
pub fn save_png_alpha(
    path: &Path,
    image: &FloatImage,
    transmittance: &FloatImage,
    sixteen: bool,
) -> Result<(), Error> {
    write_straight(PngOut::File(path), &[image], transmittance, sixteen)
}

/// Writes an RGBA PNG of a colour render with straight alpha, as
/// [`save_png_alpha`] does per channel: alpha = 1 - transmittance, each
/// colour = its intensity / alpha (0 where alpha is 0), clamped; 8-bit
/// round(colour), round(255 alpha), or (`sixteen`) round(256 colour),
/// round(65535 alpha).
pub fn save_colour_png(
    path: &Path,
    rgb: &[FloatImage; 3],
    transmittance: &FloatImage,
    sixteen: bool,
) -> Result<(), Error> {
    write_colour_png(PngOut::File(path), rgb, transmittance, sixteen)
}

/// [`save_colour_png`] to a file or to memory.
pub fn write_colour_png(
    out: PngOut,
    rgb: &[FloatImage; 3],
    transmittance: &FloatImage,
    sixteen: bool,
) -> Result<(), Error> {
    let [r, g, b] = rgb.each_ref();
    write_straight(out, &[r, g, b], transmittance, sixteen)
}

/// [`save_png_alpha`] (one plane: gray + alpha) and [`save_colour_png`]
/// (three: RGBA).
fn write_straight(
    out: PngOut,
    planes: &[&FloatImage],
    transmittance: &FloatImage,
    sixteen: bool,
) -> Result<(), Error> {
    let label = out.label();
    let err = |msg: String| Error::Image { path: label, msg };
    let (w, h) = (transmittance.width, transmittance.height);
    if planes.iter().any(|c| (c.width, c.height) != (w, h)) {
        return Err(err(
            "the intensity and transmittance planes differ in size".into()
        ));
    }
    // Per pixel: each plane straight, clamped, then alpha.
    let n = (w as usize) * (h as usize);
    let values = (0..n).flat_map(|i| {
        let a = (1.0 - f64::from(transmittance.data[i])).clamp(0.0, 1.0);
        let colour = planes.iter().map(move |p| {
            let v = if a > 0.0 {
                f64::from(p.data[i]) / a
            } else {
                0.0
            };
            (v.clamp(0.0, 255.0), false)
        });
        colour.chain(std::iter::once((a, true)))
    });
    let saved = if sixteen {
        let px: Vec<u16> = values
            .map(|(v, alpha)| {
                if alpha {
                    (v * 65535.0).round() as u16
                } else {
                    (v * 256.0).round().min(65535.0) as u16
                }
            })
            .collect();
        match planes.len() {
            1 => put_png::<image::LumaA<u16>>(out, w, h, px),
            _ => put_png::<image::Rgba<u16>>(out, w, h, px),
        }
    } else {
        let px: Vec<u8> = values
            .map(|(v, alpha)| {
                if alpha {
                    (v * 255.0).round() as u8
                } else {
                    v.round() as u8
                }
            })
            .collect();
        match planes.len() {
            1 => put_png::<image::LumaA<u8>>(out, w, h, px),
            _ => put_png::<image::Rgba<u8>>(out, w, h, px),
        }
    };
    saved.map_err(err)
}

/// Writes `px` as a PNG of pixel type `P` to `out`.
fn put_png<P>(out: PngOut, w: u32, h: u32, px: Vec<P::Subpixel>) -> Result<(), String>
where
    P: image::Pixel + image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
{
    let n = px.len();
    let img = image::ImageBuffer::<P, Vec<P::Subpixel>>::from_raw(w, h, px)
        .ok_or_else(|| format!("{n} values do not make a {w}x{h} image"))?;
    match out {
        PngOut::File(path) => img.save_with_format(path, image::ImageFormat::Png),
        PngOut::Memory(buf) => {
            buf.clear();
            img.write_to(&mut std::io::Cursor::new(buf), image::ImageFormat::Png)
        }
    }
    .map_err(|e| e.to_string())
}

/// Writes an OpenEXR image for compositing: `R = G = B = intensity / 255`
/// (linear, premultiplied by alpha, as the emission integral is), `A = 1 -
/// transmittance`, and `Z` the depth (world units from the eye, infinite
/// where the accumulated opacity never passes 1/2), all f32; a colour
/// render (`colour`) gives R, G and B their own intensities / 255.
pub fn save_exr(
    path: &Path,
    image: &FloatImage,
    colour: Option<&[FloatImage; 3]>,
    transmittance: &FloatImage,
    depth: &FloatImage,
) -> Result<(), Error> {
    use exr::prelude::{Image, SpecificChannels, WritableImage};
    let planes = ExrPlanes::new(path, image, colour, transmittance, depth)?;
    let (w, h) = (image.width as usize, image.height as usize);
    let channels = SpecificChannels::build()
        .with_channel("R")
        .with_channel("G")
        .with_channel("B")
        .with_channel("A")
        .with_channel("Z")
        .with_pixel_fn(|p: exr::math::Vec2<usize>| planes.pixel(p.1 * w + p.0));
    Image::from_channels((w, h), channels)
        .write()
        .to_file(path)
        .map_err(|e| Error::Image {
            path: path.to_path_buf(),
            msg: e.to_string(),
        })
}

/// The planes of precast's EXR pixels, for [`save_exr`] and the brick
/// parts (`parts::save`, which adds a channel): R, G, B the premultiplied
/// intensity on 0..1 (a gray image's in all three), A = 1 - T, and the
/// depth Z.
pub(crate) struct ExrPlanes<'a> {
    rgb: [&'a FloatImage; 3],
    transmittance: &'a FloatImage,
    depth: &'a FloatImage,
}

impl<'a> ExrPlanes<'a> {
    /// The planes of `image` (or `colour`'s three), checked to be of one
    /// size (`path` names the file in the error).
    pub(crate) fn new(
        path: &Path,
        image: &'a FloatImage,
        colour: Option<&'a [FloatImage; 3]>,
        transmittance: &'a FloatImage,
        depth: &'a FloatImage,
    ) -> Result<ExrPlanes<'a>, Error> {
        let rgb = colour.map_or([image, image, image], |c| c.each_ref());
        if rgb
            .iter()
            .chain([&transmittance, &depth])
            .any(|p| (p.width, p.height) != (image.width, image.height))
        {
            return Err(Error::Image {
                path: path.to_path_buf(),
                msg: "the EXR planes differ in size".into(),
            });
        }
        Ok(ExrPlanes {
            rgb,
            transmittance,
            depth,
        })
    }

    /// Pixel `i` (row-major): (R, G, B, A, Z).
    pub(crate) fn pixel(&self, i: usize) -> (f32, f32, f32, f32, f32) {
        let [r, g, b] = self.rgb.map(|c| c.data[i] / 255.0);
        (
            r,
            g,
            b,
            1.0 - self.transmittance.data[i],
            self.depth.data[i],
        )
    }
}

/// A PNG read back per channel on the 0..255 scale (16-bit samples / 256):
/// one channel for gray, R, G, B for colour; alpha apart.
pub struct Picture {
    pub width: u32,
    pub height: u32,
    /// Gray, or red, green and blue.
    pub channels: Vec<Vec<f64>>,
    pub alpha: Option<Vec<f64>>,
    pub bits: u8,
}

impl Picture {
    pub fn is_colour(&self) -> bool {
        self.channels.len() == 3
    }
    /// Channel `c` of a colour reading (a gray picture gives its gray for
    /// every channel).
    pub fn channel(&self, c: usize) -> &[f64] {
        &self.channels[c.min(self.channels.len() - 1)]
    }

    /// The picture with its channels multiplied by its alpha (as a
    /// fraction; a picture without alpha is opaque): the intensity a render
    /// carries, which `--pixel-error` bounds, where a straight-alpha PNG
    /// stores intensity / alpha.
    pub fn premultiplied(mut self) -> Picture {
        if let Some(alpha) = &self.alpha {
            // Alpha is on the channels' scale: 0..=255 (8-bit exactly,
            // 16-bit as value / 256), i.e. the file's value / 65535 as
            // `load_picture` read it.
            let scale = if self.bits == 16 { 256.0 } else { 257.0 };
            for c in &mut self.channels {
                for (v, a) in c.iter_mut().zip(alpha) {
                    *v *= a * scale / 65535.0;
                }
            }
        }
        self
    }
}

/// Reads a PNG per channel (see [`Picture`]).
pub fn load_picture(path: &Path) -> Result<Picture, Error> {
    use image::ColorType as C;
    let img = image::open(path).map_err(|e| Error::Image {
        path: path.to_path_buf(),
        msg: e.to_string(),
    })?;
    let colour = matches!(img.color(), C::Rgb8 | C::Rgba8 | C::Rgb16 | C::Rgba16);
    let has_alpha = img.color().has_alpha();
    let bits = if img.color().bytes_per_pixel() / img.color().channel_count() == 2 {
        16
    } else {
        8
    };
    let (width, height) = (img.width(), img.height());
    // Every pixel as 16-bit RGBA, then back to the file's scale.
    let scale = if bits == 16 { 256.0 } else { 257.0 };
    let px = img.to_rgba16().into_raw();
    let take = |c: usize| -> Vec<f64> {
        px.chunks_exact(4)
            .map(|p| {
                let v = f64::from(p[c]) / scale;
                if bits == 8 {
                    v.round()
                } else {
                    v
                }
            })
            .collect()
    };
    let channels = if colour {
        vec![take(0), take(1), take(2)]
    } else {
        vec![take(0)]
    };
    Ok(Picture {
        width,
        height,
        channels,
        alpha: has_alpha.then(|| take(3)),
        bits,
    })
}

/// Fraction of pixels whose intensities differ by at most `e` gray levels.
pub fn fraction_within(a: &[f64], b: &[f64], e: f64) -> Option<f64> {
    if a.len() != b.len() || a.is_empty() {
        return None;
    }
    let n = a
        .iter()
        .zip(b)
        .filter(|(x, y)| (*x - *y).abs() <= e)
        .count();
    Some(n as f64 / a.len() as f64)
}

/// RMS of intensity differences (the paper's metric, on any scale).
pub fn rms(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() != b.len() || a.is_empty() {
        return None;
    }
    let s: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum();
    Some((s / a.len() as f64).sqrt())
}

/// Writes 8-bit gray pixels as PNG.
pub fn save_gray_png(path: &Path, width: u32, height: u32, pixels: &[u8]) -> Result<(), Error> {
    put_png::<image::Luma<u8>>(PngOut::File(path), width, height, pixels.to_vec()).map_err(|msg| {
        Error::Image {
            path: path.to_path_buf(),
            msg,
        }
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

    #[test]
    fn sixteen_bit_png_round_trips_at_a_256th() {
        let img = FloatImage {
            width: 3,
            height: 2,
            data: vec![0.0, 1.0 / 256.0, 100.3, 255.0, 300.0, -2.0],
        };
        assert_eq!(img.to_u16(), vec![0, 1, 25677, 65280, 65535, 0]);
        let path = std::env::temp_dir().join(format!("precast-png16-{}.png", std::process::id()));
        img.save_png16(&path).unwrap();
        let back = load_picture(&path).unwrap();
        assert_eq!((back.width, back.height, back.bits), (3, 2, 16));
        assert!(!back.is_colour() && back.alpha.is_none());
        for (got, want) in back.channels[0].iter().zip(&img.data) {
            let want = f64::from(*want).clamp(0.0, 65535.0 / 256.0);
            assert!((got - want).abs() <= 0.5 / 256.0 + 1e-9, "{got} vs {want}");
        }
        img.save_png(&path).unwrap();
        let eight = load_picture(&path).unwrap();
        assert_eq!(eight.bits, 8);
        assert_eq!(eight.channels[0], vec![0.0, 0.0, 100.0, 255.0, 255.0, 0.0]);
        let _ = std::fs::remove_file(&path);
        assert_eq!(
            fraction_within(&[0.0, 1.0, 2.0], &[0.5, 1.0, 3.5], 0.5),
            Some(2.0 / 3.0)
        );
        assert_eq!(rms(&[0.0, 2.0], &[0.0, 0.0]), Some(2f64.sqrt()));
    }
}
