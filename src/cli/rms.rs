//! `precast rms`: the paper's accuracy metric (Sec. 5.1) between two PNGs,
//! 8- or 16-bit (`render --png16`).

use std::path::PathBuf;

use anyhow::{bail, Context as _, Result};

use precast::picture::{fraction_within, load_gray, rms};

/// RMS of pixel differences between two PNGs (Sano et al. 5.1), in gray
/// levels; 16-bit PNGs are read on the scale `render --png16` writes
/// (value / 256).
#[derive(clap::Args)]
pub struct Args {
    a: PathBuf,
    b: PathBuf,
    /// Also print the fraction of pixels within E gray levels of each other.
    #[arg(long, value_name = "E", allow_negative_numbers = true)]
    within: Option<f64>,
}

pub fn run(a: Args) -> Result<()> {
    if let Some(e) = a.within {
        if !(e.is_finite() && e >= 0.0) {
            bail!("--within must be a finite number of gray levels >= 0, got {e}");
        }
    }
    let pa = load_gray(&a.a)?;
    let pb = load_gray(&a.b)?;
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
    let r = rms(&pa.data, &pb.data).context("empty images")?;
    let max = pa
        .data
        .iter()
        .zip(&pb.data)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    if pa.bits == 8 && pb.bits == 8 {
        println!("rms {r:.6} max {max} ({} pixels)", pa.data.len());
    } else {
        println!("rms {r:.6} max {max:.4} ({} pixels)", pa.data.len());
    }
    if let Some(e) = a.within {
        let f = fraction_within(&pa.data, &pb.data, e).context("empty images")?;
        println!("within {e}: {:.4}% of pixels", 100.0 * f);
    }
    Ok(())
}
