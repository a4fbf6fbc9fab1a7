//! `precast inspect` and `precast convert`: volume files without rendering.

use std::path::PathBuf;

use anyhow::{bail, Context as _, Result};

/// Read a volume file (or DICOM series folder) and print its type, size,
/// spacing, rescale and value range: what a scene's `window` needs.
#[derive(clap::Args)]
pub struct InspectArgs {
    /// The volume file, or a DICOM series folder.
    pub volume: PathBuf,
    /// The volume (from 0) of a 4-D NIfTI file.
    #[arg(long, value_name = "N")]
    pub frame: Option<u32>,
    /// The series of a DICOM folder holding several: its index in the
    /// listing `inspect FOLDER` prints, or its Series Instance UID.
    #[arg(long, value_name = "N|UID")]
    pub series: Option<String>,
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
    /// The volume (from 0) of a 4-D NIfTI file to convert.
    #[arg(long, value_name = "N")]
    frame: Option<u32>,
    /// The series of a DICOM folder holding several (index or UID).
    #[arg(long, value_name = "N|UID")]
    series: Option<String>,
}

/// The pick of `--frame` and `--series` (a number is an index).
fn pick(frame: Option<u32>, series: Option<&str>) -> precast::formats::Pick {
    use precast::formats::dicom::SeriesChoice;
    precast::formats::Pick {
        frame,
        series: series.map(|s| match s.trim().parse() {
            Ok(i) => SeriesChoice::Index(i),
            Err(_) => SeriesChoice::Uid(s.trim().to_string()),
        }),
    }
}

/// The volume of `path` that `pick` names.
fn load(
    path: &std::path::Path,
    pick: &precast::formats::Pick,
) -> Result<precast::formats::FileVolume> {
    precast::formats::load_path_picked(path, pick)
        .with_context(|| format!("reading {}", path.display()))
}

pub fn inspect(a: InspectArgs) -> Result<()> {
    let p = pick(a.frame, a.series.as_deref());
    if a.volume.is_dir() && p.series.is_none() {
        let all = precast::formats::dicom::list_series(&a.volume)
            .with_context(|| format!("reading {}", a.volume.display()))?;
        if all.len() > 1 {
            println!(
                "{}: {} series (pick one with --series N or UID)",
                a.volume.display(),
                all.len()
            );
            for (i, s) in all.iter().enumerate() {
                println!("  [{i}] {s}");
            }
            return Ok(());
        }
    }
    let v = load(&a.volume, &p)?;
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
    let v = load(&a.input, &pick(a.frame, a.series.as_deref()))?;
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
