//! `precast rms`: the paper's accuracy metric (Sec. 5.1) between two PNGs.

use std::path::PathBuf;

use anyhow::{bail, Context as _, Result};

use precast::picture::{load_gray_png, max_diff_u8, rms_u8};

/// RMS of pixel differences between two PNGs (Sano et al. 5.1).
#[derive(clap::Args)]
pub struct Args {
    a: PathBuf,
    b: PathBuf,
}

pub fn run(a: Args) -> Result<()> {
    let (wa, ha, pa) = load_gray_png(&a.a)?;
    let (wb, hb, pb) = load_gray_png(&a.b)?;
    if (wa, ha) != (wb, hb) {
        bail!(
            "images differ in size: {} is {wa}x{ha}, {} is {wb}x{hb}",
            a.a.display(),
            a.b.display()
        );
    }
    let rms = rms_u8(&pa, &pb).context("empty images")?;
    println!(
        "rms {rms:.6} max {} ({} pixels)",
        max_diff_u8(&pa, &pb),
        pa.len()
    );
    Ok(())
}
