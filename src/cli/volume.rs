//! `precast inspect` and `precast convert`: volume files without rendering.

use std::path::PathBuf;

use anyhow::{bail, Context as _, Result};

/// Read a volume file (or DICOM series folder) and print its type, size,
/// spacing, rescale and value range: what a scene's `window` needs.
#[derive(clap::Args)]
pub struct InspectArgs {
    /// The volume file, or a DICOM series folder.
    pub volume: PathBuf,
}

/// Convert a volume between formats (.mhd/.mha/.nrrd/.nhdr/.nii/.nii.gz,
/// or a DICOM series folder for OUT ending in '/'). Without --window the
/// stored values are written as they are; with it, the renderer's
/// unsigned 8/16-bit values.
#[derive(clap::Args)]
pub struct ConvertArgs {
    /// The volume file to read, or a DICOM series folder.
    input: PathBuf,
    /// The file to write, its format by its extension (a folder ending in
    /// '/' for a DICOM series).
    output: PathBuf,
    /// Value window LO,HI (physical units), as a scene's `window`.
    #[arg(long, allow_hyphen_values = true, value_name = "LO,HI")]
    window: Option<String>,
    /// Bits (8 or 16) of the converted values (with --window).
    #[arg(long)]
    bits: Option<u8>,
    /// Compress (zlib MetaImage, gzip NRRD).
    #[arg(long)]
    compress: bool,
}

pub fn inspect(a: InspectArgs) -> Result<()> {
    let v = precast::formats::load_path(&a.volume)
        .with_context(|| format!("reading {}", a.volume.display()))?;
    let [nx, ny, nz] = v.dims;
    println!("{}", a.volume.display());
    println!("  type      {}", v.samples.scalar().name());
    println!("  dims      {nx} x {ny} x {nz}");
    println!(
        "  spacing   {} x {} x {}",
        v.spacing[0], v.spacing[1], v.spacing[2]
    );
    println!(
        "  rescale   slope {} intercept {}",
        v.rescale.0, v.rescale.1
    );
    let (code, transform) = v.orientation.describe();
    println!("  orient    {code}");
    println!("  transform {transform}");
    match v.range() {
        Some((lo, hi)) => println!("  range     {lo} ..= {hi}"),
        None => println!("  range     (no finite value)"),
    }
    if v.is_direct() {
        println!(
            "  renders   as stored ({}-bit); a window is optional",
            v.samples.scalar().bits()
        );
    } else {
        println!("  renders   only with `window = [lo, hi]` in the scene's [volume] table");
    }
    Ok(())
}

pub fn convert(a: ConvertArgs) -> Result<()> {
    let v = precast::formats::load_path(&a.input)
        .with_context(|| format!("reading {}", a.input.display()))?;
    let v = match a.window {
        Some(w) => {
            let pair = w
                .split_once(',')
                .and_then(|(lo, hi)| Some([lo.trim().parse().ok()?, hi.trim().parse().ok()?]))
                .with_context(|| format!("--window must be LO,HI (two numbers), got '{w}'"))?;
            let vol = v.to_volume(Some(pair), a.bits)?;
            let mut windowed = precast::formats::FileVolume::from_volume(&a.output, &vol);
            windowed.orientation = v.orientation;
            windowed
        }
        None if a.bits.is_some() => bail!("--bits needs --window"),
        None => v,
    };
    precast::formats::write_path(&a.output, &v, a.compress)?;
    println!("{} -> {}", a.input.display(), a.output.display());
    Ok(())
}
