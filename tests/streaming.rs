//! Volumes streamed from their file (`source`): a file volume beyond the
//! host memory budget is not read whole; its boxes, read from the file and
//! converted, are the whole volume's voxels (every format that streams,
//! every conversion); its GPU renders run in bricks read from the file and
//! equal the in-memory render, holding at most the budget on the host; uses
//! that need the whole volume and budgets too small for one brick are clear
//! errors.
//!
//! Tolerances: as `tests/bricked.rs` (1/256 gray level for intensity, 1e-6
//! transmittance, 1e-4 depth, equal sample counts): a streamed render runs
//! the bricked passes on the same voxels, so the differences measured are 0.

mod common;

use std::path::{Path, PathBuf};

use precast::formats::{self, FileVolume, Samples};
use precast::gpu::GpuRenderer;
use precast::params::{Method, RenderOptions};
use precast::render::{Backend, Renderer};
use precast::scene::{LoadOptions, Scene};

fn scene_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name)
}

fn load(path: &Path, budget: Option<u64>) -> Scene {
    Scene::load_with(
        path,
        &LoadOptions {
            host_memory_budget: budget,
        },
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

/// Host bytes of reading `scene`'s whole volume from 8- or 16-bit samples
/// (`source::host_bytes`).
fn whole_host_bytes(scene: &Scene) -> u64 {
    let n: u64 = scene.volume.dims().iter().map(|&d| u64::from(d)).product();
    precast::source::host_bytes(n, u64::from(scene.volume.bits() / 8))
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| if x == y { 0.0 } else { (x - y).abs() })
        .fold(0.0f32, f32::max)
}

fn opts(method: Method) -> RenderOptions {
    RenderOptions {
        method,
        width: 40,
        height: 32,
        step: 0.5,
        ..RenderOptions::default()
    }
}

#[test]
fn streamed_renders_equal_in_memory_renders() {
    let ctx = common::own_ctx();
    for name in ["jaw.toml", "head_ct.toml"] {
        let path = scene_path(name);
        let resident = load(&path, None);
        assert!(resident.volume.resident().is_some());
        // A quarter of the whole volume: several bricks, none holding more.
        let budget = whole_host_bytes(&resident) / 4;
        let streamed = load(&path, Some(budget));
        assert!(
            streamed.volume.resident().is_none(),
            "{name}: a volume beyond the host budget is streamed"
        );
        assert_eq!(
            (
                streamed.volume.dims(),
                streamed.volume.spacing(),
                streamed.volume.bits()
            ),
            (
                resident.volume.dims(),
                resident.volume.spacing(),
                resident.volume.bits()
            )
        );
        let mut whole = GpuRenderer::new(&ctx, &resident.volume).unwrap();
        let mut bricked = GpuRenderer::new(&ctx, &streamed.volume).unwrap();
        assert!(!bricked.renders_whole(&opts(Method::Rsc)));
        // One pass: a streamed render is bricked, and a bricked render
        // makes one pass at E.
        let per_pixel = RenderOptions {
            pixel_error: Some(1.0),
            refine: 1.0,
            ..opts(Method::Adaptive)
        };
        for o in [
            opts(Method::Rsc),
            opts(Method::Scr),
            opts(Method::Adaptive),
            per_pixel,
        ] {
            let label = format!("{name} {:?} pixel {:?}", o.method, o.pixel_error);
            let a = whole
                .render(&resident.camera, &resident.transfer, &o)
                .unwrap();
            let b = bricked
                .render(&streamed.camera, &streamed.transfer, &o)
                .unwrap_or_else(|e| panic!("{label}: {e}"));
            assert_eq!(a.stats.bricks, None, "{label}");
            let n = b.stats.bricks.unwrap_or(0);
            assert!(n >= 2, "{label}: {n} bricks");
            let peak = b.stats.host_bytes_peak.unwrap_or(u64::MAX);
            assert!(
                peak > 0 && peak <= budget,
                "{label}: host peak {peak} for a budget of {budget}"
            );
            let di = max_diff(&a.image.data, &b.image.data);
            let dt = max_diff(&a.transmittance.data, &b.transmittance.data);
            let dd = max_diff(&a.depth.data, &b.depth.data);
            assert!(di <= 1.0 / 256.0, "{label}: intensity differs by {di}");
            assert!(dt <= 1e-6, "{label}: transmittance differs by {dt}");
            assert!(dd <= 1e-4, "{label}: depth differs by {dd}");
            assert_eq!(
                (a.stats.samples, a.stats.scr_samples, a.stats.segments),
                (b.stats.samples, b.stats.scr_samples, b.stats.segments),
                "{label}: sample counts"
            );
            assert!(a.stats.samples > 0, "{label}: nothing rendered");
            if let (Some(x), Some(y)) = (&a.error_map, &b.error_map) {
                let de = max_diff(&x.data, &y.data);
                assert!(de <= 1.0 / 256.0, "{label}: error map differs by {de}");
            }
        }
        // The same content identity (a `--brick` part's render id).
        let fnv = precast::experiment::fnv1a;
        assert_eq!(
            resident.volume.content_hash(1, fnv).unwrap(),
            streamed.volume.content_hash(1, fnv).unwrap(),
            "{name}: content hash"
        );
    }
    common::assert_validation_clean(&ctx);
}

/// A signed 16-bit test volume with negative values and a pattern that
/// makes every voxel distinct enough to catch an off-by-one box.
fn signed_volume(dims: [u32; 3]) -> Vec<i16> {
    let n = dims.iter().product::<u32>() as i32;
    (0..n).map(|i| ((i * 37) % 811 - 300) as i16).collect()
}

fn write_files(dir: &Path) -> Vec<(String, String)> {
    let dims = [11, 9, 7];
    let spacing = [0.5, 0.75, 1.25];
    let file = |samples: Samples| {
        FileVolume::new(&dir.join("x"), dims, spacing, samples, (1.0, 0.0)).unwrap()
    };
    let base = signed_volume(dims);
    let i16v = file(Samples::I16(base.clone()));
    let u16v = file(Samples::U16(
        base.iter()
            .map(|&v| (i32::from(v) + 300) as u16 * 61)
            .collect(),
    ));
    let u8v = file(Samples::U8(
        base.iter()
            .map(|&v| ((i32::from(v) + 300) / 4) as u8)
            .collect(),
    ));
    let f32v = file(Samples::F32(
        base.iter().map(|&v| f32::from(v) * 0.37).collect(),
    ));
    let mut cases = Vec::new();
    for (tag, v) in [("i16", &i16v), ("u16", &u16v), ("u8", &u8v), ("f32", &f32v)] {
        for ext in ["mhd", "nrrd"] {
            let p = dir.join(format!("{tag}.{ext}"));
            formats::write_path(&p, v, false).unwrap();
            cases.push((
                tag.to_string(),
                format!("kind = \"file\"\npath = {:?}\n", p),
            ));
        }
        let raw = dir.join(format!("{tag}.raw"));
        formats::raw::write_samples(&raw, v, formats::Endian::Big).unwrap();
        cases.push((
            tag.to_string(),
            format!(
                "kind = \"raw\"\npath = {raw:?}\ndims = [11, 9, 7]\ntype = \"{}\"\n\
                 endian = \"big\"\nspacing = [0.5, 0.75, 1.25]\n",
                tag
            ),
        ));
    }
    cases
}

const VIEW: &str = r#"
[camera]
projection = "orthographic"
eye = [0.0, -40.0, 0.0]
target = [0.0, 0.0, 0.0]
up = [0.0, 0.0, 1.0]
height = 12.0

[[iso]]
value = 60.0
opacity = 0.5
thickness = 1.0
"#;

fn scene_text(volume: &str, extra: &str) -> String {
    format!("[volume]\n{volume}{extra}\n{VIEW}")
}

fn parse(text: &str, budget: u64) -> Result<Scene, precast::error::Error> {
    Scene::parse_with(
        text,
        Path::new("<test scene>"),
        Path::new("/"),
        &LoadOptions {
            host_memory_budget: Some(budget),
        },
    )
}

#[test]
fn streamed_boxes_are_the_whole_volume_converted() {
    let dir = common::files::temp_dir("stream_boxes");
    let cases = write_files(&dir);
    let mut checked = 0;
    for (tag, volume) in &cases {
        // Conversions: as stored (unsigned only), requantized to the other
        // bit count, through a window at 8 and 16 bits, and a crop.
        let mut extras = vec![
            "window = [-120.0, 250.0]\nbits = 8\n".to_string(),
            "window = [-120.0, 250.0]\nbits = 16\n".to_string(),
            "window = [-50.0, 90.0]\ncrop = { start = [2, 1, 3], size = [7, 6, 4] }\n".to_string(),
        ];
        if tag == "u16" || tag == "u8" {
            extras.push(String::new());
            extras.push(format!("bits = {}\n", if tag == "u8" { 16 } else { 8 }));
        }
        for extra in &extras {
            let text = scene_text(volume, extra);
            let resident = parse(&text, u64::MAX).unwrap_or_else(|e| panic!("{e}"));
            let streamed = parse(&text, 1).unwrap_or_else(|e| panic!("{e}"));
            let label = format!("{volume} {extra}");
            assert!(resident.volume.resident().is_some(), "{label}");
            assert!(streamed.volume.resident().is_none(), "{label}");
            let whole = resident.volume.whole().unwrap();
            assert_eq!(streamed.volume.dims(), whole.dims, "{label}");
            assert_eq!(streamed.volume.bits(), whole.bits, "{label}");
            assert_eq!(streamed.volume.spacing(), whole.spacing, "{label}");
            let d = whole.dims;
            for (lo, size) in [
                ([0, 0, 0], d),
                ([1, 2, 0], [3, 4, 2]),
                ([d[0] - 2, d[1] - 1, d[2] - 3], [2, 1, 3]),
            ] {
                let got = streamed.volume.read_box(lo, size).unwrap();
                assert_eq!(
                    got,
                    whole.crop(lo, size).unwrap(),
                    "{label} box {lo:?}+{size:?}"
                );
            }
            let fnv = precast::experiment::fnv1a;
            assert_eq!(
                resident.volume.content_hash(7, fnv).unwrap(),
                streamed.volume.content_hash(7, fnv).unwrap(),
                "{label}"
            );
            checked += 1;
        }
    }
    // 4 types x 3 files x 3 conversions, and 2 more for the 2 unsigned.
    assert_eq!(checked, 4 * 3 * 3 + 2 * 3 * 2);
}

#[test]
fn streamed_volume_errors_are_clear() {
    let dir = common::files::temp_dir("stream_errors");
    let cases = write_files(&dir);
    let (_, i16_mhd) = cases
        .iter()
        .find(|(t, v)| t == "i16" && v.contains(".mhd"))
        .unwrap();
    // Signed data streamed without a window: refused at load, as whole.
    let e = parse(&scene_text(i16_mhd, ""), 1)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("window"), "{e}");

    // Uses that need the whole volume on the host.
    let text = scene_text(i16_mhd, "window = [-120.0, 250.0]\n");
    let sc = parse(&text, 1).unwrap();
    let e = Renderer::new(&sc, Backend::Cpu, None)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("host memory budget") && e.contains("11x9x7"),
        "{e}"
    );

    // A budget too small for the smallest brick's read.
    let ctx = common::own_ctx();
    let gpu_error = |sc: &Scene| {
        let mut g = GpuRenderer::new(&ctx, &sc.volume).unwrap();
        g.render(&sc.camera, &sc.transfer, &opts(Method::Rsc))
            .expect_err("the render fails")
            .to_string()
    };
    let e = gpu_error(&sc);
    assert!(
        e.contains("host memory budget") && e.contains("--host-memory-budget at least"),
        "{e}"
    );

    // A short data file: found at load, naming the file.
    let raw = dir.join("short.raw");
    std::fs::write(&raw, vec![0u8; 11 * 9 * 7 - 1]).unwrap();
    let short = format!("kind = \"raw\"\npath = {raw:?}\ndims = [11, 9, 7]\ntype = \"u8\"\n");
    let e = parse(&scene_text(&short, ""), 1).err().unwrap().to_string();
    assert!(e.contains("truncated") && e.contains("short.raw"), "{e}");

    // A NaN voxel deep in a float file: found by the brick that reads it,
    // naming the file and the box.
    let mut values: Vec<f32> = (0..11 * 9 * 7).map(|i| i as f32).collect();
    values[11 * 9 * 5 + 11 * 4 + 6] = f32::NAN;
    let nan = FileVolume::new(
        &dir.join("nan.mhd"),
        [11, 9, 7],
        [1.0; 3],
        Samples::F32(values),
        (1.0, 0.0),
    )
    .unwrap();
    let p = dir.join("nan.mhd");
    formats::write_path(&p, &nan, false).unwrap();
    let text = scene_text(
        &format!("kind = \"file\"\npath = {p:?}\n"),
        "window = [0.0, 600.0]\n",
    );
    let sc = parse(&text, 3000).unwrap();
    assert!(sc.volume.resident().is_none());
    let e = gpu_error(&sc);
    assert!(
        e.contains("NaN") && e.contains("nan.raw") && e.contains("box"),
        "{e}"
    );
    common::assert_validation_clean(&ctx);
}

/// A file of more than `Volume::MAX_VOXELS` voxels (a sparse 4 GiB raw
/// file: no disk blocks) loads streamed under the default budget, and its
/// render plans bricks that each fit the device and the host budget. (Not
/// rendered: its attribute pass alone would take hours on llvmpipe.)
#[test]
fn a_file_beyond_max_voxels_streams() {
    let dir = common::files::temp_dir("stream_huge");
    let raw = dir.join("huge.raw");
    let dims = [2048u32, 2048, 1024];
    let voxels: u64 = dims.iter().map(|&d| u64::from(d)).product();
    assert!(voxels > precast::volume::Volume::MAX_VOXELS);
    std::fs::File::create(&raw)
        .unwrap()
        .set_len(voxels)
        .unwrap();
    let text = scene_text(
        &format!("kind = \"raw\"\npath = {raw:?}\ndims = [2048, 2048, 1024]\ntype = \"u8\"\n"),
        "",
    );
    let sc = Scene::parse(&text, Path::new("<test scene>"), Path::new("/")).unwrap();
    assert!(
        sc.volume.resident().is_none(),
        "streamed whatever the budget"
    );
    assert_eq!(sc.volume.dims(), dims);
    let e = sc.volume.whole().err().unwrap().to_string();
    assert!(e.contains("beyond 2147483648"), "{e}");
    // A box deep in the file reads (zeros: the file is sparse).
    let b = sc.volume.read_box([2000, 1000, 1020], [8, 8, 4]).unwrap();
    assert!(b.data.iter().all(|&v| v == 0));

    let ctx = common::own_ctx();
    let g = GpuRenderer::new(&ctx, &sc.volume).unwrap();
    let o = opts(Method::Adaptive);
    assert!(!g.renders_whole(&o));
    let plan = g.plan_bricks(&o).unwrap();
    let budget = sc.volume.host_budget().unwrap();
    let max3d = ctx.limits().max_image_dimension3_d;
    assert!(plan.len() >= 2);
    for b in &plan {
        let (lo, hi) = b.voxel_box();
        let size = [0, 1, 2].map(|a| hi[a] - lo[a]);
        assert!(size.iter().all(|&n| n <= max3d), "{size:?}");
        assert!(g.brick_host_bytes(size) <= budget, "{size:?}");
    }
    std::fs::remove_file(&raw).unwrap();
}
