//! `precast rms`: the paper's accuracy metric (Sec. 5.1) between two PNGs,
//! 8- or 16-bit (`render --png16`): on gray levels for gray images, per
//! channel (R, G, B, and alpha where both have it) when either is colour;
//! with `--premultiplied`, on the channels times alpha.

use std::path::PathBuf;

use anyhow::{bail, Context as _, Result};

use precast::picture::{fraction_within, load_picture, rms, Picture};

/// RMS of pixel differences between two PNGs (Sano et al. 5.1), in gray
/// levels; 16-bit PNGs are read on the scale `render --png16` writes
/// (value / 256).
#[derive(clap::Args)]
pub struct Args {
    /// The first PNG (8- or 16-bit, gray or colour).
    a: PathBuf,
    /// The second PNG, of the same size.
    b: PathBuf,
    /// Also print the share of pixels within E gray levels of each other
    /// (in every channel, for colour).
    #[arg(long, value_name = "E", allow_negative_numbers = true)]
    within: Option<f64>,
    /// With --within: fail (exit 1, after printing) unless at least P
    /// percent of pixels are within E. P is a percentage in 0..=100, as
    /// printed (99.9 means 99.9 %, not 0.999), with or without a
    /// trailing '%'.
    #[arg(
        long,
        value_name = "P",
        requires = "within",
        allow_negative_numbers = true
    )]
    min_share: Option<String>,
    /// Compare each channel times its image's alpha (the intensity a render
    /// carries, which `--pixel-error` bounds) rather than the straight
    /// values a PNG with alpha stores, which divide by alpha.
    #[arg(long)]
    premultiplied: bool,
}

pub fn run(a: Args) -> Result<()> {
    if let Some(e) = a.within {
        if !(e.is_finite() && e >= 0.0) {
            bail!("--within must be a finite number of gray levels >= 0, got {e}");
        }
    }
    let min_share = a.min_share.as_deref().map(parse_percent).transpose()?;
    let (mut pa, mut pb) = (load_picture(&a.a)?, load_picture(&a.b)?);
    if a.premultiplied {
        (pa, pb) = (pa.premultiplied(), pb.premultiplied());
    }
    if (pa.width, pa.height) != (pb.width, pb.height) {
        bail!(
            "images differ in size: {} is {}x{}, {} is {}x{}",
            a.a.display(),
            pa.width,
            pa.height,
            a.b.display(),
            pb.width,
            pb.height
        );
    }
    let max_diff = |x: &[f64], y: &[f64]| {
        x.iter()
            .zip(y)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max)
    };
    let wide = pa.bits == 16 || pb.bits == 16;
    let n = pa.channels[0].len();
    if !pa.is_colour() && !pb.is_colour() {
        let (x, y) = (&pa.channels[0], &pb.channels[0]);
        let r = rms(x, y).context("empty images")?;
        let max = max_diff(x, y);
        if wide {
            println!("rms {r:.6} max {max:.4} ({n} pixels)");
        } else {
            println!("rms {r:.6} max {max} ({n} pixels)");
        }
        if let Some(e) = a.within {
            let f = fraction_within(x, y, e).context("empty images")?;
            println!("within {e}: {:.4}% of pixels", 100.0 * f);
            return check_share(f, e, min_share);
        }
        return Ok(());
    }
    // Colour: per channel (a gray image stands for equal channels).
    let mut parts = Vec::new();
    for (c, name) in ["r", "g", "b"].iter().enumerate() {
        let (x, y) = (pa.channel(c), pb.channel(c));
        let r = rms(x, y).context("empty images")?;
        parts.push(format!("{name} {r:.6} (max {:.4})", max_diff(x, y)));
    }
    if let (Some(x), Some(y)) = (&pa.alpha, &pb.alpha) {
        let r = rms(x, y).context("empty images")?;
        parts.push(format!("alpha {r:.6} (max {:.4})", max_diff(x, y)));
    }
    println!("rms {} ({n} pixels)", parts.join(", "));
    if let Some(e) = a.within {
        let f = within_all(&pa, &pb, e);
        println!("within {e} in every channel: {:.4}% of pixels", 100.0 * f);
        return check_share(f, e, min_share);
    }
    Ok(())
}

/// `--min-share`'s value: a percentage in 0..=100, optionally ending in '%'.
fn parse_percent(s: &str) -> Result<f64> {
    let t = s.trim();
    let t = t.strip_suffix('%').unwrap_or(t).trim_end();
    match t.parse::<f64>() {
        Ok(p) if (0.0..=100.0).contains(&p) => Ok(p),
        _ => bail!("--min-share takes a percentage from 0 to 100 (99.9 for 99.9 %), got '{s}'"),
    }
}

/// Fails when the share `f` (0..1) of pixels within `e` is below `min`
/// percent. The share is a count over the pixel count, so a slack far
/// below one pixel's share keeps a percentage written in decimal (99.9 of
/// 1000 pixels) from failing on its own rounding.
fn check_share(f: f64, e: f64, min: Option<f64>) -> Result<()> {
    match min {
        Some(p) if 100.0 * f + 1e-9 < p => bail!(
            "{:.4}% of pixels are within {e}, below --min-share {p}%",
            100.0 * f
        ),
        _ => Ok(()),
    }
}

/// Share of pixels whose R, G and B all differ by at most `e`.
fn within_all(a: &Picture, b: &Picture, e: f64) -> f64 {
    let n = a.channels[0].len();
    let ok = (0..n)
        .filter(|&i| (0..3).all(|c| (a.channel(c)[i] - b.channel(c)[i]).abs() <= e))
        .count();
    ok as f64 / n.max(1) as f64
}
