//! `precast composite`: the parts of a bricked render (`render --brick`)
//! composited front to back per pixel (`precast::parts`).

use std::path::PathBuf;

use anyhow::Result;

/// Composite the parts of a bricked render into one PNG (RGBA for a colour render).
#[derive(clap::Args)]
pub struct Args {
    /// The parts (`render --brick i/N -o PART.exr`), all of them, any order.
    #[arg(required = true)]
    parts: Vec<PathBuf>,
    /// The PNG to write.
    #[arg(short, long, value_name = "FILE")]
    out: PathBuf,
    /// Write a 16-bit PNG (as `render --png16`: gray, or RGBA for colour parts).
    #[arg(long)]
    png16: bool,
}

pub fn run(a: Args) -> Result<()> {
    let parts = a
        .parts
        .iter()
        .map(|p| precast::parts::load(p))
        .collect::<Result<Vec<_>, _>>()?;
    let (images, transmittance) = precast::parts::composite_parts(&parts)?;
    match <[_; 3]>::try_from(images) {
        // A colour render's: RGBA with straight alpha, as `render` writes it.
        Ok(rgb) => precast::picture::save_colour_png(&a.out, &rgb, &transmittance, a.png16)?,
        Err(gray) => match gray.first() {
            Some(image) if a.png16 => image.save_png16(&a.out)?,
            Some(image) => image.save_png(&a.out)?,
            None => anyhow::bail!("the parts hold no intensity"),
        },
    }
    println!(
        "{}: {} parts composited, {}x{}",
        a.out.display(),
        parts.len(),
        transmittance.width,
        transmittance.height
    );
    Ok(())
}
