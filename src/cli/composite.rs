//! `precast composite`: the parts of a bricked render (`render --brick`)
//! composited front to back per pixel (`precast::parts`).

use std::path::PathBuf;

use anyhow::Result;

/// Composite the parts of a bricked render into one PNG.
#[derive(clap::Args)]
pub struct Args {
    /// The parts (`render --brick i/N -o PART.exr`), all of them, any order.
    #[arg(required = true)]
    parts: Vec<PathBuf>,
    #[arg(short, long)]
    out: PathBuf,
    /// Write a 16-bit gray PNG (as `render --png16`).
    #[arg(long)]
    png16: bool,
}

pub fn run(a: Args) -> Result<()> {
    let parts = a
        .parts
        .iter()
        .map(|p| precast::parts::load(p))
        .collect::<Result<Vec<_>, _>>()?;
    let (image, _transmittance) = precast::parts::composite_parts(&parts)?;
    if a.png16 {
        image.save_png16(&a.out)?;
    } else {
        image.save_png(&a.out)?;
    }
    println!(
        "{}: {} parts composited, {}x{}",
        a.out.display(),
        parts.len(),
        image.width,
        image.height
    );
    Ok(())
}
