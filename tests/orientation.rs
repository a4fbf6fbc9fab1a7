//! Patient orientation end to end: one analytic phantom with asymmetric
//! markers (a sphere on the patient's left, a cube anterior), stored in
//! eight orientations (axis flips and permutations, one oblique at 30
//! degrees) as MetaImage, NRRD, NIfTI (sform only and qform only) and
//! DICOM, renders the same image from one patient-space camera and from
//! the anterior view, on the CPU and the GPU; every file reads back with
//! the transform it was written with; `info` prints each one's code; and
//! the picture is the right way round (the sphere on the image's right
//! from the front, as a radiologist sees the patient).

#[path = "common/cli.rs"]
mod cli_common;
mod common;

use std::path::{Path, PathBuf};

use glam::{DMat3, DVec3};
use precast::formats::{self, FileVolume, Samples};
use precast::orientation::{Orientation, View};
use precast::render::{Backend, Renderer};
use precast::scene::Scene;

/// Voxels of the RAS grid along patient x, y, z, and their spacing (mm):
/// all different, so a permutation read as another shows.
const N: [u32; 3] = [28, 24, 20];
const S: [f64; 3] = [1.0, 1.25, 1.0];
/// Where the phantom's centre (and every grid's centre) lies, RAS mm: off
/// the origin, so a file whose origin is ignored renders shifted.
const CENTRE: DVec3 = DVec3::new(3.0, -2.0, 5.0);

/// A smooth step from 1 (inside, `d < -1.5`) to 0 (`d > 1.5`): every
/// boundary of the phantom is 3 mm wide, so a grid of 1-1.25 mm resolves
/// it and resampling on another grid changes the image little.
fn inside(d: f64) -> f64 {
    let t = ((1.5 - d) / 3.0).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// The phantom at RAS offset `q` from [`CENTRE`]: a body (ball of radius 7,
/// value 80), a sphere of radius 2.5 on the patient's left (x = -9) and a
/// cube of half-edge 2.5 anterior (y = +9) and a little superior, both
/// value 200; zero 13 mm out, inside every grid's box.
fn phantom(q: DVec3) -> f64 {
    let body = 80.0 * inside(q.length() - 7.0);
    let sphere = 200.0 * inside((q - DVec3::new(-9.0, 0.0, 0.0)).length() - 2.5);
    let c = (q - DVec3::new(0.0, 9.0, 2.0)).abs();
    let cube = 200.0 * inside(c.max_element() - 2.5);
    body.max(sphere).max(cube)
}

/// One orientation: for each index axis the patient axis it runs along and
/// its sign, and the code `info` prints for it.
struct Aligned {
    name: &'static str,
    axes: [(usize, f64); 3],
}

/// The seven axis-aligned orientations: RAS (the reference), the
/// radiological LAS of NIfTI, the LPS of most axial DICOM, an inverted
/// stack, two sagittal and one coronal permutation.
const ALIGNED: [Aligned; 7] = [
    Aligned {
        name: "RAS",
        axes: [(0, 1.0), (1, 1.0), (2, 1.0)],
    },
    Aligned {
        name: "LAS",
        axes: [(0, -1.0), (1, 1.0), (2, 1.0)],
    },
    Aligned {
        name: "LPS",
        axes: [(0, -1.0), (1, -1.0), (2, 1.0)],
    },
    Aligned {
        name: "RAI",
        axes: [(0, 1.0), (1, 1.0), (2, -1.0)],
    },
    Aligned {
        name: "ASL",
        axes: [(1, 1.0), (2, 1.0), (0, -1.0)],
    },
    Aligned {
        name: "RSP",
        axes: [(0, 1.0), (2, 1.0), (1, -1.0)],
    },
    Aligned {
        name: "PIR",
        axes: [(1, -1.0), (2, -1.0), (0, 1.0)],
    },
];

/// The oblique orientation: the RAS grid turned 30 degrees about S, on a
/// larger grid (38 x 32 x 20) so that its box holds the whole phantom.
const OBLIQUE_DIMS: [u32; 3] = [38, 32, 20];

fn unit(axis: usize, sign: f64) -> DVec3 {
    let mut v = DVec3::ZERO;
    v[axis] = sign;
    v
}

/// The origin that puts a grid of `dims`, `spacing` along `axes` centred
/// on [`CENTRE`].
fn centred(axes: DMat3, dims: [u32; 3], spacing: [f64; 3]) -> DVec3 {
    let half = (DVec3::from_array(dims.map(f64::from)) - 1.0) * 0.5 * DVec3::from_array(spacing);
    CENTRE - axes * half
}

/// The RAS reference grid's values, x fastest: the phantom at the voxel
/// centres, rounded to 8 bits.
fn reference_values() -> Vec<u8> {
    let origin = centred(DMat3::IDENTITY, N, S);
    let mut v = Vec::new();
    for z in 0..N[2] {
        for y in 0..N[1] {
            for x in 0..N[0] {
                let p = origin + DVec3::new(x as f64, y as f64, z as f64) * DVec3::from_array(S);
                v.push(phantom(p - CENTRE).round() as u8);
            }
        }
    }
    v
}

/// The phantom stored in orientation `o`: the reference grid's own values
/// (the same voxels in another order, so every difference in a render is
/// the reader's or the renderer's).
fn aligned_volume(o: &Aligned, reference: &[u8]) -> FileVolume {
    let dims = o.axes.map(|(a, _)| N[a]);
    let spacing = o.axes.map(|(a, _)| S[a]);
    let axes = DMat3::from_cols(
        unit(o.axes[0].0, o.axes[0].1),
        unit(o.axes[1].0, o.axes[1].1),
        unit(o.axes[2].0, o.axes[2].1),
    );
    let mut data = Vec::with_capacity(reference.len());
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let mut r = [0u32; 3];
                for (a, idx) in [i, j, k].into_iter().enumerate() {
                    let (p, s) = o.axes[a];
                    r[p] = if s > 0.0 { idx } else { N[p] - 1 - idx };
                }
                let at = (r[2] * N[1] + r[1]) * N[0] + r[0];
                data.push(reference[at as usize]);
            }
        }
    }
    volume(dims, spacing, data, axes)
}

/// The phantom sampled on the oblique grid.
fn oblique_volume() -> FileVolume {
    let (s, c) = 30f64.to_radians().sin_cos();
    let axes = DMat3::from_cols(DVec3::new(c, s, 0.0), DVec3::new(-s, c, 0.0), DVec3::Z);
    sampled(OBLIQUE_DIMS, S, axes)
}

/// The phantom sampled on a grid of `dims`, `spacing` along `axes`, centred
/// on [`CENTRE`] shifted by `shift` (mm).
fn sampled_at(dims: [u32; 3], spacing: [f64; 3], axes: DMat3, shift: DVec3) -> FileVolume {
    let origin = centred(axes, dims, spacing) + shift;
    let mut data = Vec::new();
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let idx = DVec3::new(i as f64, j as f64, k as f64) * DVec3::from_array(spacing);
                let p = origin + axes * idx;
                data.push(phantom(p - CENTRE).round() as u8);
            }
        }
    }
    let mut v = volume(dims, spacing, data, axes);
    v.orientation.origin = origin;
    v
}

fn sampled(dims: [u32; 3], spacing: [f64; 3], axes: DMat3) -> FileVolume {
    sampled_at(dims, spacing, axes, DVec3::ZERO)
}

fn volume(dims: [u32; 3], spacing: [f64; 3], data: Vec<u8>, axes: DMat3) -> FileVolume {
    let mut v = FileVolume::new(
        Path::new("phantom"),
        dims,
        spacing,
        Samples::U8(data),
        (1.0, 0.0),
    )
    .unwrap();
    v.orientation = Orientation::new(
        [axes.x_axis, axes.y_axis, axes.z_axis],
        centred(axes, dims, spacing),
    )
    .unwrap();
    v
}

/// The containers each orientation is written in.
#[derive(Clone, Copy, Debug)]
enum Format {
    Mhd,
    Nrrd,
    /// NIfTI with its qform code zeroed: the sform alone places it.
    NiftiSform,
    /// NIfTI with its sform code zeroed: the quaternion alone places it.
    NiftiQform,
    Dicom,
}

const FORMATS: [Format; 5] = [
    Format::Mhd,
    Format::Nrrd,
    Format::NiftiSform,
    Format::NiftiQform,
    Format::Dicom,
];

/// Writes `v` as `name` in `format` under `dir`; the path to read.
fn write(dir: &Path, name: &str, format: Format, v: &FileVolume) -> PathBuf {
    let path = match format {
        Format::Mhd => dir.join(format!("{name}.mha")),
        Format::Nrrd => dir.join(format!("{name}.nrrd")),
        Format::NiftiSform => dir.join(format!("{name}-sform.nii")),
        Format::NiftiQform => dir.join(format!("{name}-qform.nii")),
        Format::Dicom => dir.join(format!("{name}-dicom/")),
    };
    formats::write_path(&path, v, false).unwrap();
    // nifti1.h: qform_code is the i16 at byte 252, sform_code at 254.
    let zero = match format {
        Format::NiftiSform => Some(252),
        Format::NiftiQform => Some(254),
        _ => None,
    };
    if let Some(at) = zero {
        let mut b = std::fs::read(&path).unwrap();
        assert_ne!(b[at], 0, "the writer sets both codes");
        b[at..at + 2].copy_from_slice(&0i16.to_le_bytes());
        std::fs::write(&path, b).unwrap();
    }
    path
}

/// A scene of `path` with `camera` (the body of its `[camera]` table, in
/// patient space), rendered by R(SC) at step 0.5 at 40 x 40 with two
/// translucent and opaque surfaces and a light fixed in the patient.
fn scene(path: &Path, camera: &str) -> Scene {
    let text = format!(
        r#"
[volume]
kind = "file"
path = "{}"

[camera]
space = "patient"
{camera}

[[iso]]
value = 40.5
opacity = 0.3
thickness = 1.0

[[iso]]
value = 140.5
opacity = 0.9
thickness = 1.0

[shading]
view = [0.0, 1.0, 0.0]

[[light]]
direction = [0.5, 0.6, 0.62]

[render]
method = "rsc"
step = 0.5
width = 40
height = 40
"#,
        path.display()
    );
    Scene::parse(&text, Path::new("<orientation scene>"), Path::new("."))
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The fixed patient camera: from the front, right and above (RAS), up
/// superior; the markers and the body all in view.
const FIXED: &str = r#"projection = "orthographic"
eye = [43.0, 48.0, 35.0]
target = [3.0, -2.0, 5.0]
up = [0.0, 0.0, 1.0]
height = 36.0"#;

/// The anterior camera of the patient box `bounds`, written out as a patient
/// camera (to render another file as the anterior view of this one).
fn anterior_of(bounds: (DVec3, DVec3)) -> String {
    let c = View::Anterior.camera(bounds, 1.0);
    let height = match c.projection {
        precast::camera::Projection::Orthographic { height } => height,
        precast::camera::Projection::Perspective { .. } => unreachable!("views are orthographic"),
    };
    let v = |p: DVec3| format!("[{:?}, {:?}, {:?}]", p.x, p.y, p.z);
    format!(
        "projection = \"orthographic\"\neye = {}\ntarget = {}\nup = {}\nheight = {height:?}",
        v(c.eye),
        v(c.target),
        v(c.up)
    )
}

fn render(scene: &Scene, backend: Backend) -> precast::picture::FloatImage {
    let ctx = matches!(backend, Backend::Gpu).then(common::ctx);
    let mut r = Renderer::new(scene, backend, ctx).unwrap();
    r.render(&scene.camera, &scene.render).unwrap().image
}

/// The reference values and the RAS file holding them, in `dir`.
fn reference_file(dir: &Path) -> (Vec<u8>, PathBuf) {
    let reference = reference_values();
    let v = aligned_volume(&ALIGNED[0], &reference);
    let path = write(dir, "reference", Format::Mhd, &v);
    (reference, path)
}

/// RMS below 1/256 gray level: what the seven axis-aligned files must meet
/// against the RAS one. They hold the same voxels in another order, so the
/// reconstruction, classification and shading meet the same numbers; what
/// is left is floating-point rounding in another order of operations (f64
/// on the CPU, f32 on the GPU).
const SAME: f64 = 1.0 / 256.0;

/// Each aligned orientation in every format renders the RAS file's image
/// from the fixed patient camera and from `view = "anterior"`, CPU and
/// GPU; a file read as if it stored no orientation does not (so the test
/// sees orientation at all), and from the front the sphere is on the
/// image's right.
#[test]
fn every_aligned_file_renders_the_reference_image() {
    let dir = common::files::temp_dir("aligned");
    let (reference, ras) = reference_file(&dir);
    let anterior = "view = \"anterior\"";
    let mut want = Vec::new();
    for camera in [FIXED, anterior] {
        let s = scene(&ras, camera);
        let (cpu, gpu) = (render(&s, Backend::Cpu), render(&s, Backend::Gpu));
        // GPU against CPU within gpu_vs_cpu.rs's bound for R(SC) (f32
        // against f64: at most one 8-bit level at any pixel, RMS below 0.1).
        let (rms, max) = common::diff_u8(&gpu, &cpu);
        assert!(rms < 0.1 && max <= 1, "RAS GPU vs CPU: rms {rms} max {max}");
        want.push((camera, cpu, gpu));
    }
    // From the front the patient's left is on the viewer's right: the
    // sphere (x = -9 of 40 px over ~31 mm) brightens the right third.
    let front = &want[1].1;
    let third = |x0: u32| -> f64 {
        let mut s = 0.0;
        for y in 0..front.height {
            for x in x0..x0 + front.width / 3 {
                s += f64::from(front.data[(y * front.width + x) as usize]);
            }
        }
        s
    };
    let (left, right) = (third(0), third(front.width - front.width / 3));
    assert!(
        right > 1.5 * left,
        "anterior view: sphere side {right} vs {left}: mirrored?"
    );

    for o in &ALIGNED[1..] {
        let v = aligned_volume(o, &reference);
        for format in FORMATS {
            let path = write(&dir, o.name, format, &v);
            for (camera, cpu, gpu) in &want {
                let s = scene(&path, camera);
                let c = render(&s, Backend::Cpu);
                let g = render(&s, Backend::Gpu);
                let (rc, rg) = (common::rms_f(&c, cpu), common::rms_f(&g, gpu));
                eprintln!(
                    "{} {format:?} {}: rms cpu {rc:.2e} gpu {rg:.2e}",
                    o.name,
                    &camera[..8]
                );
                assert!(rc < SAME, "{} {format:?} CPU: RMS {rc} vs RAS", o.name);
                assert!(rg < SAME, "{} {format:?} GPU: RMS {rg} vs RAS", o.name);
            }
        }
        // Without its orientation (the same voxels taken as RAS) the
        // picture changes far beyond the tolerance: the comparison above
        // sees orientation.
        let mut bare = v.clone();
        bare.orientation = Orientation {
            axes: DMat3::IDENTITY,
            origin: centred(DMat3::IDENTITY, v.dims, v.spacing),
        };
        let path = write(&dir, &format!("{}-bare", o.name), Format::Mhd, &bare);
        let c = render(&scene(&path, FIXED), Backend::Cpu);
        let moved = common::rms_f(&c, &want[0].1);
        assert!(
            moved > 2.0,
            "{}: ignoring the orientation changed only RMS {moved}",
            o.name
        );
    }
    common::assert_validation_clean(&common::ctx());
}

/// The oblique file, in every format, renders the RAS image within what
/// resampling the phantom on another grid costs: at most twice the RMS
/// between the RAS grid and the same grid shifted by half a voxel along
/// every axis (a resampling no rotation is involved in; the rotated grid's
/// points lie at most that far from the reference's). The anterior view
/// frames the oblique file's larger patient box, so it is compared with
/// the RAS file seen from that same patient camera.
#[test]
fn the_oblique_file_renders_within_the_resampling_tolerance() {
    let dir = common::files::temp_dir("oblique");
    let (_, ras) = reference_file(&dir);
    let half = DVec3::from_array(S) * 0.5;
    let shifted = write(
        &dir,
        "shifted",
        Format::Mhd,
        &sampled_at(N, S, DMat3::IDENTITY, half),
    );
    let v = oblique_volume();
    let bounds = v.orientation.bounding_box(v.dims, v.spacing);
    let front = anterior_of(bounds);
    for (label, camera, own) in [
        ("fixed", FIXED, FIXED),
        ("anterior", front.as_str(), "view = \"anterior\""),
    ] {
        let r = scene(&ras, camera);
        let (cpu, gpu) = (render(&r, Backend::Cpu), render(&r, Backend::Gpu));
        let tolerance = 2.0 * common::rms_f(&render(&scene(&shifted, camera), Backend::Cpu), &cpu);
        assert!(
            tolerance > SAME,
            "the shifted grid must differ to set a tolerance"
        );
        for format in FORMATS {
            let path = write(&dir, "oblique", format, &v);
            let s = scene(&path, own);
            let (c, g) = (render(&s, Backend::Cpu), render(&s, Backend::Gpu));
            let (rc, rg) = (common::rms_f(&c, &cpu), common::rms_f(&g, &gpu));
            eprintln!("oblique {format:?} {label}: rms cpu {rc:.3} gpu {rg:.3} (tolerance {tolerance:.3})");
            assert!(
                rc < tolerance,
                "oblique {format:?} {label} CPU: RMS {rc} > {tolerance}"
            );
            assert!(
                rg < tolerance,
                "oblique {format:?} {label} GPU: RMS {rg} > {tolerance}"
            );
        }
    }
    common::assert_validation_clean(&common::ctx());
}

/// Every voxel of a file read back lies where the written volume put it,
/// with its value: the transform round-trips through every writer (a
/// DICOM series whose k axis runs against the slice normal reads back in
/// the other slice order, the same voxels at the same places).
#[test]
fn every_format_reads_back_the_written_transform() {
    let dir = common::files::temp_dir("round-trip");
    let reference = reference_values();
    let mut cases: Vec<(String, FileVolume)> = ALIGNED
        .iter()
        .map(|o| (o.name.to_string(), aligned_volume(o, &reference)))
        .collect();
    cases.push(("oblique".into(), oblique_volume()));
    for (name, v) in &cases {
        for format in FORMATS {
            let path = write(&dir, name, format, v);
            let back = formats::load_path(&path).unwrap();
            let what = format!("{name} {format:?}");
            let aligned = back.orientation.axes.x_axis.abs().max_element() > 1.0 - 1e-9;
            if !matches!(format, Format::Dicom) {
                assert_eq!(back.dims, v.dims, "{what}");
                let d = (back.orientation.axes - v.orientation.axes).abs();
                let worst = d.x_axis.max(d.y_axis).max(d.z_axis).max_element();
                // f32 header fields (NIfTI) hold directions to ~1e-7.
                assert!(worst < 1e-6, "{what}: directions off by {worst}");
                let o = (back.orientation.origin - v.orientation.origin)
                    .abs()
                    .max_element();
                assert!(o < 1e-4, "{what}: origin off by {o}");
                assert!(aligned || name == "oblique", "{what}");
            }
            // Each read voxel at a written voxel's place, with its value.
            let written = v.orientation.placement(v.dims, v.spacing);
            let sp = DVec3::from_array(v.spacing);
            let half = (DVec3::from_array(v.dims.map(f64::from)) - 1.0) * 0.5;
            let [nx, ny, nz] = back.dims;
            let mut checked = 0;
            for k in (0..nz).step_by(3) {
                for j in (0..ny).step_by(3) {
                    for i in (0..nx).step_by(3) {
                        let idx = DVec3::new(i as f64, j as f64, k as f64);
                        let p = back.orientation.patient(idx, back.spacing);
                        let w = written.point(p) / sp + half;
                        let r = w.round();
                        assert!(
                            (w - r).abs().max_element() < 1e-3,
                            "{what}: voxel {idx} at {w}"
                        );
                        let at = ((r.z as u32 * v.dims[1] + r.y as u32) * v.dims[0] + r.x as u32)
                            as usize;
                        let b = ((k * ny + j) * nx + i) as usize;
                        assert_eq!(back.value(b), v.value(at), "{what}: voxel {idx}");
                        checked += 1;
                    }
                }
            }
            assert!(checked > 300, "{what}: {checked} voxels");
        }
    }
}

/// `info` (and `inspect`) print each orientation's three-letter code; for
/// a DICOM series the k letter is the slice normal's (i x j), the order the
/// reader sorts slices in.
#[test]
fn info_prints_each_orientation_code() {
    let dir = common::files::temp_dir("codes");
    let reference = reference_values();
    let mut cases: Vec<(&str, FileVolume)> = ALIGNED
        .iter()
        .map(|o| (o.name, aligned_volume(o, &reference)))
        .collect();
    cases.push(("RAS", oblique_volume()));
    for (i, (code, v)) in cases.iter().enumerate() {
        for format in FORMATS {
            let path = write(&dir, &format!("v{i}"), format, v);
            let want = match format {
                Format::Dicom => {
                    let normal = v.orientation.axes.x_axis.cross(v.orientation.axes.y_axis);
                    let flipped = normal.dot(v.orientation.axes.z_axis) < 0.0;
                    let mut c: Vec<char> = code.chars().collect();
                    if flipped {
                        c[2] = precast::orientation::opposite(c[2]);
                    }
                    c.into_iter().collect()
                }
                _ => code.to_string(),
            };
            let out = cli_common::precast(["info".as_ref(), path.as_os_str()], false);
            let text = String::from_utf8_lossy(&out.stdout);
            assert!(
                out.status.success(),
                "{}: {}",
                path.display(),
                String::from_utf8_lossy(&out.stderr)
            );
            let line = text
                .lines()
                .find(|l| l.trim_start().starts_with("orient"))
                .unwrap_or("");
            let printed = line
                .split_whitespace()
                .nth(1)
                .unwrap_or("")
                .trim_end_matches(',');
            assert_eq!(printed, want, "{} {format:?}: {line}", path.display());
            if i == 7 {
                assert!(line.contains("oblique"), "{line}");
            }
        }
    }
}

/// `render --view anterior` on a scene written for another camera gives the
/// image of the scene file's `view = "anterior"`, for the RAS file and a
/// permuted one, and the two files agree.
#[test]
fn the_view_flag_frames_the_patient() {
    let dir = common::files::temp_dir("view-flag");
    let reference = reference_values();
    let mut images = Vec::new();
    for o in [&ALIGNED[0], &ALIGNED[6]] {
        let path = write(
            &dir,
            o.name,
            Format::NiftiSform,
            &aligned_volume(o, &reference),
        );
        let scene_path = dir.join(format!("{}.toml", o.name));
        let text = format!(
            "[volume]\nkind = \"file\"\npath = \"{}\"\n\n[camera]\nprojection = \"orthographic\"\n\
             eye = [0.0, 0.0, 50.0]\nup = [0.0, 1.0, 0.0]\nheight = 30.0\n\n[[iso]]\nvalue = 140.5\n\
             opacity = 0.9\nthickness = 1.0\n",
            path.display()
        );
        std::fs::write(&scene_path, text).unwrap();
        let png = dir.join(format!("{}.png", o.name));
        let out = cli_common::precast(
            [
                "render".as_ref(),
                scene_path.as_os_str(),
                "-o".as_ref(),
                png.as_os_str(),
                "--backend".as_ref(),
                "cpu".as_ref(),
                "--view".as_ref(),
                "anterior".as_ref(),
                "--size".as_ref(),
                "40".as_ref(),
            ],
            false,
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        images.push(image::open(&png).unwrap().to_luma8().into_raw());
    }
    assert_eq!(images[0], images[1], "RAS and PIR files from the front");
    assert!(images[0].iter().any(|&v| v > 0), "the markers are in view");
}
