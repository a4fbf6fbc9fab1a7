//! The value projections (`blend = "mip" | "minip" | "average"`) against
//! closed forms, CPU and GPU, and the GPU against the CPU reference on the
//! shipped scenes.
//!
//! The closed forms: 16-bit fields that Catmull-Rom reproduces exactly (a
//! quadratic: the cubic is third-order accurate, Keys 1981) and that
//! trilinear interpolation reproduces exactly (a linear field), seen
//! along -z by an orthographic camera whose rays run through voxel
//! columns, clipped to where every tap is inside the volume. Along such a
//! ray the samples are the chord's subinterval midpoints, so the
//! projection of each pixel follows from the field by hand.

mod common;

use std::path::Path;

use precast::blend::{extremum_bound, gray_scale, mean_bound, Blend};
use precast::camera::pixel_ray;
use precast::formats::{self, FileVolume};
use precast::grid::Grid;
use precast::params::{Method, RenderOptions};
use precast::render::{Backend, Rendered, Renderer};
use precast::scene::Scene;
use precast::volume::Volume;

/// The test volume's edge and the clip box's index-space faces (world =
/// index - 11.5): every sample's 4^3 Catmull-Rom taps lie inside.
const N: u32 = 24;
const CLIP_LO: f64 = 2.2;
const CLIP_HI: f64 = 20.2;
/// The constant step: 26 subintervals of the 18-voxel chord, h = 18/26.
const STEP: f64 = 0.7;

/// f32 bound of a GPU projection against the exact one, gray levels: a
/// Catmull-Rom sum of 64 taps rounds by at most 64 * 2^-24 times the sum
/// of |weight x value| (the weights' absolute sum is at most 1.25^3 <
/// 1.96), full scale 255 gray levels; an average's 26 additions add 26 *
/// 2^-24 * 255. The positions (index coordinates below 24, f32) move a
/// sample by 2e-6 voxel, under 1e-5 gray level on these fields.
const GPU_TOL: f64 = (64.0 * 1.96 + 26.0) * 255.0 / 16_777_216.0 + 1e-5;

/// The CPU reference is f64, its image planes f32: one rounding of a
/// value below 255 gray levels, 2^-24 x 255.
const CPU_TOL: f64 = 255.0 / 16_777_216.0;

fn write_volume(name: &str, f: impl Fn(f64, f64, f64) -> f64) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("precast-projections-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut data = Vec::new();
    for z in 0..N {
        for y in 0..N {
            for x in 0..N {
                let v = f(x as f64, y as f64, z as f64);
                assert!((0.0..65536.0).contains(&v) && v.fract() == 0.0);
                data.push(v as u16);
            }
        }
    }
    let vol = Volume::new([N; 3], [1.0; 3], 16, data).unwrap();
    let path = dir.join(format!("{name}.mhd"));
    formats::write_path(&path, &FileVolume::from_volume(&path, &vol), false).unwrap();
    path
}

fn scene(volume: &Path) -> Scene {
    let (lo, hi) = (CLIP_LO - 11.5, CLIP_HI - 11.5);
    common::parse(&format!(
        r#"
[volume]
kind = "file"
path = "{}"

[camera]
projection = "orthographic"
eye = [0.0, 0.0, 50.0]
target = [0.0, 0.0, 0.0]
up = [0.0, 1.0, 0.0]
height = 24.0

[[iso]]
value = 30000.5
opacity = 0.5
thickness = 1.0

[clip]
min = [{lo:?}, {lo:?}, {lo:?}]
max = [{hi:?}, {hi:?}, {hi:?}]
"#,
        volume.display()
    ))
}

fn opts(sc: &Scene, method: Method, blend: Blend) -> RenderOptions {
    RenderOptions {
        method,
        blend,
        step: STEP,
        width: N,
        height: N,
        ..sc.render.clone()
    }
}

/// The sample positions z of a ray along -z through the clip box: the
/// midpoints of its n = ceil(L / step) subintervals, from the top face.
fn sample_z() -> Vec<f64> {
    let len = CLIP_HI - CLIP_LO;
    let n = (len / STEP).ceil() as usize;
    let h = len / n as f64;
    (0..n).map(|i| CLIP_HI - (i as f64 + 0.5) * h).collect()
}

/// Renders on `backend` and checks every pixel against `expect(x, y)` (a
/// raw value, `None` for a ray outside the clip box) within `tol` gray
/// levels.
fn check(
    sc: &Scene,
    backend: Backend,
    o: &RenderOptions,
    tol: f64,
    expect: impl Fn(f64, f64) -> Option<f64>,
) -> Rendered {
    let ctx = common::ctx();
    let mut r = Renderer::new(sc, backend, Some(ctx.clone())).unwrap();
    let out = r.render(&sc.camera, o).unwrap();
    let grid = Grid::new([N; 3], [1.0; 3]);
    let scale = gray_scale(16);
    for py in 0..N {
        for px in 0..N {
            let (origin, d) = pixel_ray(&sc.camera, &grid, px, py, N, N);
            assert!((d - glam::DVec3::NEG_Z).length() < 1e-12);
            let inside = |c: f64| c > CLIP_LO && c < CLIP_HI;
            let i = (py * N + px) as usize;
            let (got, t) = (
                f64::from(out.image.data[i]),
                f64::from(out.transmittance.data[i]),
            );
            let want = expect(origin.x, origin.y).filter(|_| inside(origin.x) && inside(origin.y));
            match want {
                Some(v) => {
                    let want = v * scale;
                    assert!(
                        (got - want).abs() <= tol && t == 0.0,
                        "{backend:?} {:?} {:?} pixel ({px}, {py}): {got} against {want} (T {t})",
                        o.method,
                        o.blend
                    );
                }
                None => assert!(got == 0.0 && t == 1.0, "pixel ({px}, {py}) took a sample"),
            }
        }
    }
    if backend == Backend::Gpu {
        common::assert_validation_clean(&ctx);
    }
    out
}

/// The quadratic f = A - k |p - c|^2 (c = (11, 12, 11)): R(SC)'s MIP,
/// MinIP and average are, per pixel, the field at the best, worst and
/// mean of the samples' squared distances from c along z. The MIP falls
/// short of the true maximum A - k r^2 by k (distance of the nearest
/// sample)^2, at most `extremum_bound(h, 2k)`; the average exceeds the
/// chord's exact mean by `mean_bound(h, 2k)` exactly (the midpoint rule on
/// a quadratic). Both differences are 4-6 raw values (0.016-0.023 gray
/// levels), well above the GPU's tolerance, so a projection that sampled
/// elsewhere or weighed its samples otherwise fails.
#[test]
fn quadratic_field_closed_forms() {
    let (a, k, c) = (50_000.0, 50.0, [11.0, 12.0, 11.0]);
    let path = write_volume("quadratic", |x, y, z| {
        a - k * ((x - c[0]).powi(2) + (y - c[1]).powi(2) + (z - c[2]).powi(2))
    });
    let sc = scene(&path);
    let zs = sample_z();
    let n = zs.len() as f64;
    let h = (CLIP_HI - CLIP_LO) / n;
    let d2: Vec<f64> = zs.iter().map(|z| (z - c[2]).powi(2)).collect();
    let nearest = d2.iter().copied().fold(f64::INFINITY, f64::min);
    let farthest = d2.iter().copied().fold(0.0, f64::max);
    let mean = d2.iter().sum::<f64>() / n;
    // The closed forms' own identities: the nearest sample is within h/2
    // of c, and the samples' mean square distance is the chord's exact
    // one less h^2 / 12 (so the average exceeds the exact mean by k h^2 /
    // 6 = mean_bound(h, 2 k)).
    assert!(k * nearest <= extremum_bound(h, 2.0 * k) + 1e-9);
    let exact = ((CLIP_HI - c[2]).powi(3) - (CLIP_LO - c[2]).powi(3)) / (3.0 * (CLIP_HI - CLIP_LO));
    assert!((k * (exact - mean) - mean_bound(h, 2.0 * k)).abs() < 1e-9);
    let r2 = |x: f64, y: f64| (x - c[0]).powi(2) + (y - c[1]).powi(2);
    for (backend, tol) in [(Backend::Cpu, CPU_TOL), (Backend::Gpu, GPU_TOL)] {
        let o = opts(&sc, Method::Rsc, Blend::Mip);
        check(&sc, backend, &o, tol, |x, y| {
            Some(a - k * (r2(x, y) + nearest))
        });
        let o = opts(&sc, Method::Rsc, Blend::Minip);
        check(&sc, backend, &o, tol, |x, y| {
            Some(a - k * (r2(x, y) + farthest))
        });
        let o = opts(&sc, Method::Rsc, Blend::Average);
        check(&sc, backend, &o, tol, |x, y| {
            Some(a - k * (r2(x, y) + mean))
        });
    }
}

/// A linear field f = 30000 + 300 x + 500 y + 700 z, which both R(SC) and
/// (SC)R reproduce: seen along -z the MIP is the first sample's value,
/// the MinIP the last one's, and the average the chord's centre value
/// (the midpoint rule is exact on a line).
#[test]
fn linear_field_closed_forms() {
    let f = |x: f64, y: f64, z: f64| 30_000.0 + 300.0 * x + 500.0 * y + 700.0 * z;
    let path = write_volume("linear", f);
    let sc = scene(&path);
    let zs = sample_z();
    let (first, last) = (zs[0], zs[zs.len() - 1]);
    let centre = 0.5 * (CLIP_LO + CLIP_HI);
    for method in [Method::Rsc, Method::Scr] {
        for (backend, tol) in [(Backend::Cpu, CPU_TOL), (Backend::Gpu, GPU_TOL)] {
            let mip = check(&sc, backend, &opts(&sc, method, Blend::Mip), tol, |x, y| {
                Some(f(x, y, first))
            });
            check(
                &sc,
                backend,
                &opts(&sc, method, Blend::Minip),
                tol,
                |x, y| Some(f(x, y, last)),
            );
            check(
                &sc,
                backend,
                &opts(&sc, method, Blend::Average),
                tol,
                |x, y| Some(f(x, y, centre)),
            );
            // The MIP's depth: the first sample, h / 2 inside the top face
            // (the eye is 50 above the centre: world z 8.7 is 41.3 away).
            let i = (12 * N + 12) as usize;
            let h = (CLIP_HI - CLIP_LO) / zs.len() as f64;
            let want = 50.0 - (CLIP_HI - 11.5) + h / 2.0;
            let got = f64::from(mip.depth.data[i]);
            assert!(
                (got - want).abs() < 1e-4,
                "{backend:?} depth {got} against {want}"
            );
        }
    }
}

/// Largest colour slope of a table, per raw value (what carries a value's
/// rounding into its colour).
fn colour_slope(sc: &Scene) -> f64 {
    let Some(t) = sc.transfer.table.as_ref().filter(|t| t.is_colour()) else {
        return 0.0;
    };
    t.colour
        .windows(2)
        .filter(|w| w[1][0] > w[0][0])
        .map(|w| {
            (1..4)
                .map(|c| ((w[1][c] - w[0][c]) / (w[1][0] - w[0][0])).abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

/// The GPU's projections equal the CPU reference's on the shipped scenes,
/// gray and colour, R(SC) and (SC)R, within the f32 bound: the
/// reconstruction's rounding (as `GPU_TOL`), an average's additions
/// (one 2^-24 x 255 per sample of the longest chord), and the f32 sample
/// positions (2^-24 of the largest index coordinate, twice, times the
/// steepest value change a voxel's Catmull-Rom reconstruction allows,
/// `layout::FAR_GRADIENT_MARGIN` of the full range). A colour table
/// carries the gray difference through its steepest slope.
#[test]
fn gpu_projections_match_the_cpu_on_the_shipped_scenes() {
    let ctx = common::ctx();
    for name in [
        "marschner.toml",
        "jaw.toml",
        "head_ct.toml",
        "shepp_logan.toml",
        "marschner_colour.toml",
        "head_ct_colour.toml",
    ] {
        let sc = common::shipped(name);
        let dims = sc.volume.dims();
        let edge = f64::from(*dims.iter().max().unwrap_or(&1));
        let diag = f64::from(dims[0])
            .hypot(f64::from(dims[1]))
            .hypot(f64::from(dims[2]));
        let step = 0.5;
        let eps = 1.0 / 16_777_216.0;
        let tol = (64.0 * 1.96 + diag / step + 2.0) * 255.0 * eps
            + 2.0 * edge * eps * f64::from(precast::layout::FAR_GRADIENT_MARGIN) * 255.0;
        let scale = gray_scale(sc.volume.bits());
        let colour_tol = tol * (1.0 + 255.0 * colour_slope(&sc) / scale);
        let mut g = Renderer::new(&sc, Backend::Gpu, Some(ctx.clone())).unwrap();
        let mut c = Renderer::new(&sc, Backend::Cpu, None).unwrap();
        for method in [Method::Rsc, Method::Scr] {
            for blend in [Blend::Mip, Blend::Minip, Blend::Average] {
                let o = RenderOptions {
                    method,
                    blend,
                    step,
                    width: 40,
                    height: 40,
                    ..sc.render.clone()
                };
                let (gi, ci) = (
                    g.render(&sc.camera, &o).unwrap(),
                    c.render(&sc.camera, &o).unwrap(),
                );
                let worst = |a: &[f32], b: &[f32]| {
                    a.iter()
                        .zip(b)
                        .map(|(x, y)| (f64::from(*x) - f64::from(*y)).abs())
                        .fold(0.0, f64::max)
                };
                let what = format!("{name} {method:?} {blend:?}");
                let t = worst(&gi.transmittance.data, &ci.transmittance.data);
                assert!(t == 0.0, "{what}: the rays that took samples differ");
                // A ray whose subinterval count ceil(L / step) f32 and f64
                // put on either side of an integer takes its samples
                // elsewhere, and its projection differs by up to its
                // sampling error: at most one subinterval per ray in the
                // totals, and such rays are rare (2 of 1600 pixels on the
                // phantom's MIP, none elsewhere): at most 0.5 % of pixels
                // may exceed the bound.
                let (gs, cs) = (gi.stats.samples as f64, ci.stats.samples as f64);
                assert!(
                    (gs - cs).abs() <= 1600.0,
                    "{what}: {gs} against {cs} samples"
                );
                let planes: Vec<(&[f32], &[f32], f64)> = match (&gi.colour, &ci.colour) {
                    (Some(gc), Some(cc)) => gc
                        .iter()
                        .zip(cc.iter())
                        .map(|(a, b)| (&a.data[..], &b.data[..], colour_tol))
                        .collect(),
                    (None, None) => vec![(&gi.image.data[..], &ci.image.data[..], tol)],
                    _ => panic!("{what}: one backend coloured, the other not"),
                };
                for (a, b, tol) in planes {
                    let over = a
                        .iter()
                        .zip(b)
                        .filter(|(x, y)| (f64::from(**x) - f64::from(**y)).abs() > tol)
                        .count();
                    eprintln!(
                        "{what}: largest difference {:.2e} (bound {tol:.2e}), {over} pixels over",
                        worst(a, b)
                    );
                    assert!(over <= 8, "{what}: {over} of 1600 pixels beyond {tol}");
                }
                assert_eq!(gi.stats.blend, blend.name());
            }
        }
    }
    common::assert_validation_clean(&ctx);
}

/// Under a pixel budget the GPU's walk (blocks passed over whole, regions
/// sampled at the budget's spacing) lands within the budget of the CPU's
/// on the shipped scenes: both results are values of the same field, a
/// MIP's at most E below its maximum and never above it (a MinIP's
/// mirrored), so they differ by at most E, plus the f32 rounding of the
/// GPU's reconstruction and sample positions (as in the constant-step
/// comparison above: its sum of |weight x value| and the positions'
/// 2^-24 of the largest index coordinate, twice, times the steepest
/// change a voxel's reconstruction allows); and they take the same samples up to the ceilings
/// f32 and f64 segment lengths put on either side of an integer (0.5 %).
#[test]
fn gpu_pixel_budget_matches_the_cpu_on_the_shipped_scenes() {
    let ctx = common::ctx();
    for name in ["jaw.toml", "head_ct.toml", "shepp_logan.toml"] {
        let sc = common::shipped(name);
        let edge = f64::from(*sc.volume.dims().iter().max().unwrap_or(&1));
        let eps = 1.0 / 16_777_216.0;
        let tol = (64.0 * 1.96 + 2.0) * 255.0 * eps
            + 2.0 * edge * eps * f64::from(precast::layout::FAR_GRADIENT_MARGIN) * 255.0;
        let mut g = Renderer::new(&sc, Backend::Gpu, Some(ctx.clone())).unwrap();
        let mut c = Renderer::new(&sc, Backend::Cpu, None).unwrap();
        for (blend, e) in [(Blend::Mip, 1.0), (Blend::Minip, 0.5), (Blend::Mip, 0.25)] {
            let o = RenderOptions {
                method: Method::Adaptive,
                blend,
                pixel_error: Some(e),
                width: 48,
                height: 48,
                ..sc.render.clone()
            };
            let (gi, ci) = (
                g.render(&sc.camera, &o).unwrap(),
                c.render(&sc.camera, &o).unwrap(),
            );
            let what = format!("{name} {blend:?} E {e}");
            let worst = gi
                .image
                .data
                .iter()
                .zip(&ci.image.data)
                .map(|(x, y)| (f64::from(*x) - f64::from(*y)).abs())
                .fold(0.0, f64::max);
            eprintln!("{what}: largest difference {worst:.3e}");
            assert!(worst <= e + tol, "{what}: GPU and CPU {worst} apart");
            let (gs, cs) = (gi.stats.samples as f64, ci.stats.samples as f64);
            assert!(
                (gs - cs).abs() <= 5e-3 * cs,
                "{what}: GPU {gs} against CPU {cs} samples"
            );
        }
    }
    common::assert_validation_clean(&ctx);
}

/// What a projection cannot do is refused by name: the adaptive method
/// without a pixel budget (the paper's E_b bounds compositing), a pixel
/// budget at a constant step, and a colour projection in parts.
#[test]
fn refusals_name_the_blend() {
    let sc = common::shipped("marschner.toml");
    let adaptive = RenderOptions {
        method: Method::Adaptive,
        blend: Blend::Mip,
        ..RenderOptions::default()
    };
    let e = adaptive.validate().unwrap_err();
    assert!(
        e.contains("blend = \"mip\" with the adaptive method needs a pixel error budget"),
        "{e}"
    );
    let budget = RenderOptions {
        method: Method::Rsc,
        blend: Blend::Average,
        pixel_error: Some(1.0),
        ..RenderOptions::default()
    };
    let e = budget.validate().unwrap_err();
    assert!(
        e.contains("a pixel error budget needs the adaptive method"),
        "{e}"
    );
    let colour = common::shipped("marschner_colour.toml");
    let part = RenderOptions {
        method: Method::Rsc,
        blend: Blend::Mip,
        width: 8,
        height: 8,
        brick: Some(precast::brick::Brick::whole(colour.volume.dims())),
        ..RenderOptions::default()
    };
    let mut r = Renderer::new(&colour, Backend::Cpu, None).unwrap();
    let e = r.render(&colour.camera, &part).unwrap_err().to_string();
    assert!(
        e.contains("a colour mip cannot be rendered in parts"),
        "{e}"
    );
    // The gray scene's part renders.
    let mut r = Renderer::new(&sc, Backend::Cpu, None).unwrap();
    let gray_part = RenderOptions {
        brick: Some(precast::brick::Brick::whole(sc.volume.dims())),
        ..part
    };
    assert!(r.render(&sc.camera, &gray_part).is_ok());
}

/// Under a pixel budget E (the adaptive method's projection), CPU and
/// GPU, on fields whose true projection is known in closed form: an
/// oblique ridge f = A - k ((x - 11) + 2 (y - 12))^2 seen along (1, 0, -1)
/// (its MIP is A where the ray crosses the ridge's plane inside the clip
/// box, else the nearer chord end's value), its negative for the MinIP,
/// and the blob of `quadratic_field_closed_forms` for the average (the
/// mean of a quadratic along the chord). Catmull-Rom reproduces both
/// fields, so every pixel is within E of the closed form, never beyond it
/// on the wrong side for a MIP / MinIP (a sample is a value of the field),
/// and its map is at least its actual error.
#[test]
fn pixel_budget_meets_closed_forms() {
    let (a, k) = (40_000.0, 30.0);
    let ridge = |x: f64, y: f64| (x - 11.0) + 2.0 * (y - 12.0);
    // (The ridge's values: |u| <= 11 + 2 * 12 = 35, k u^2 <= 36750.)
    let up = write_volume("ridge_up", |x, y, _| a - k * ridge(x, y).powi(2));
    let down = write_volume("ridge_down", |x, y, _| {
        20_000.0 - a + k * ridge(x, y).powi(2) + 20_000.0
    });
    let (kb, c) = (50.0, [11.0, 12.0, 11.0]);
    let blob = write_volume("blob", |x, y, z| {
        50_000.0 - kb * ((x - c[0]).powi(2) + (y - c[1]).powi(2) + (z - c[2]).powi(2))
    });
    let scale = gray_scale(16);
    let grid = Grid::new([N; 3], [1.0; 3]);
    let oblique = |sc: &mut Scene| {
        sc.camera.eye = glam::DVec3::new(-30.0, 0.0, 30.0);
        sc.camera.target = glam::DVec3::ZERO;
    };
    let cases: [(&Path, Blend, f64); 3] = [
        (&up, Blend::Mip, 1.0),
        (&down, Blend::Minip, 0.5),
        (&blob, Blend::Average, 2.0),
    ];
    for (path, blend, e) in cases {
        let mut sc = scene(path);
        if blend != Blend::Average {
            oblique(&mut sc);
        }
        let o = RenderOptions {
            method: Method::Adaptive,
            blend,
            pixel_error: Some(e),
            width: N,
            height: N,
            ..sc.render.clone()
        };
        let bounds = o.clip.bounds(&grid);
        let ctx = common::ctx();
        let mut samples: Vec<f64> = Vec::new();
        for backend in [Backend::Cpu, Backend::Gpu] {
            let mut r = Renderer::new(&sc, backend, Some(ctx.clone())).unwrap();
            let out = r.render(&sc.camera, &o).unwrap();
            let map = out.error_map.as_ref().expect("a pixel budget's map");
            let tol = if backend == Backend::Gpu {
                GPU_TOL
            } else {
                CPU_TOL
            };
            let mut sampled = 0;
            for py in 0..N {
                for px in 0..N {
                    let (origin, d) = pixel_ray(&sc.camera, &grid, px, py, N, N);
                    let Some((t0, t1)) = precast::clip::clip_chord(origin, d, &bounds) else {
                        continue;
                    };
                    let at = |t: f64| origin + d * t;
                    let truth = match blend {
                        Blend::Mip | Blend::Minip => {
                            let (u0, u1) = (ridge(at(t0).x, at(t0).y), ridge(at(t1).x, at(t1).y));
                            let closest = if u0 * u1 <= 0.0 {
                                0.0
                            } else {
                                u0.abs().min(u1.abs())
                            };
                            if blend == Blend::Mip {
                                a - k * closest * closest
                            } else {
                                20_000.0 - a + k * closest * closest + 20_000.0
                            }
                        }
                        _ => {
                            // f(t) = q0 + q1 t + q2 t^2 along the ray.
                            let p0 = origin - glam::DVec3::from_array(c);
                            let (q0, q1, q2) = (
                                50_000.0 - kb * p0.length_squared(),
                                -2.0 * kb * p0.dot(d),
                                -kb * d.length_squared(),
                            );
                            q0 + q1 * (t0 + t1) / 2.0 + q2 * (t0 * t0 + t0 * t1 + t1 * t1) / 3.0
                        }
                    } * scale;
                    let i = (py * N + px) as usize;
                    let got = f64::from(out.image.data[i]);
                    // A MIP's samples never exceed the field's maximum, a
                    // MinIP's never fall below its minimum.
                    let signed = match blend {
                        Blend::Mip => truth - got,
                        Blend::Minip => got - truth,
                        _ => (truth - got).abs(),
                    };
                    let what = format!("{backend:?} {blend:?} pixel ({px}, {py})");
                    assert!(signed >= -tol, "{what}: {got} beyond the true {truth}");
                    assert!(
                        signed <= e + tol,
                        "{what}: {got} more than {e} from {truth}"
                    );
                    let m = f64::from(map.data[i]);
                    assert!(
                        m <= e + tol && signed <= m + tol,
                        "{what}: map {m}, error {signed}"
                    );
                    sampled += 1;
                }
            }
            assert!(
                sampled > 100,
                "{blend:?}: only {sampled} rays met the clip box"
            );
            samples.push(out.stats.samples as f64);
            if backend == Backend::Gpu {
                common::assert_validation_clean(&ctx);
            }
        }
        // The GPU's walk takes the CPU's samples: the same subintervals
        // per region (blend.glsl mirrors blend::projection_subintervals),
        // up to ceilings that f32 and f64 segment lengths put on either
        // side of an integer (0.5 % of the samples).
        let (cs, gs) = (samples[0], samples[1]);
        assert!(
            (gs - cs).abs() <= 5e-3 * cs,
            "{blend:?}: GPU {gs} against CPU {cs} samples"
        );
    }
}

/// The parts of a projection (`render --brick i/N`, here on the CPU
/// reference) combine by its blend into the whole render: the largest of
/// the parts' values for a MIP, the smallest for a MinIP, the sum of the
/// mean's shares for an average (`parts::composite_parts`, what `precast
/// composite` runs), through the EXR files parts are written as.
#[test]
fn parts_combine_by_the_blend() {
    let sc = common::shipped("head_ct.toml");
    let dir = std::env::temp_dir().join(format!("precast-projection-parts-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut r = Renderer::new(&sc, Backend::Cpu, None).unwrap();
    for blend in [Blend::Mip, Blend::Minip, Blend::Average] {
        let o = RenderOptions {
            method: Method::Rsc,
            blend,
            step: 0.5,
            width: 24,
            height: 24,
            ..sc.render.clone()
        };
        let whole = r.render(&sc.camera, &o).unwrap();
        let mut parts = Vec::new();
        for i in 0..3 {
            let shard = precast::batch::Shard { index: i, count: 3 };
            let brick = precast::brick::Brick::for_view(&sc.volume, &sc.camera, shard).unwrap();
            let part = r
                .render(
                    &sc.camera,
                    &RenderOptions {
                        brick: Some(brick),
                        ..o.clone()
                    },
                )
                .unwrap();
            let path = dir.join(format!("{}-{i}.exr", blend.name()));
            precast::parts::save(&path, &part, i, 3, "test").unwrap();
            parts.push(precast::parts::load(&path).unwrap());
        }
        assert!(parts.iter().all(|p| p.blend == blend));
        let (images, t) = precast::parts::composite_parts(&parts).unwrap();
        // (Sums of f32 shares in another order than the whole render's:
        // a few ulps of 255.)
        for (i, (a, b)) in images[0].data.iter().zip(&whole.image.data).enumerate() {
            assert!(
                (a - b).abs() <= 1e-4,
                "{blend:?} pixel {i}: parts {a} whole {b}"
            );
            assert_eq!(
                t.data[i], whole.transmittance.data[i],
                "{blend:?} pixel {i}"
            );
        }
    }
}

/// The looseness docs/design.md ("Projections") quotes for the test
/// fields, from the library's own bounds: on the blob (second derivative
/// 2k = 100 in every direction) an interior region's m2 is 3 x 1.25^2 x
/// 100 = 468.75, 4.7x it; on the ridge (second differences 60 along x,
/// 240 along y, mixed 120) 4.6875 x 240 + 2.8125 x 120 = 1462.5, 4.9x
/// its largest directional second derivative 2k |grad u|^2 = 300, and 49x
/// the 30 along the test camera's rays, (1, 0, -1) / sqrt 2.
#[test]
fn bounds_of_the_test_fields() {
    let (k, c) = (50.0, [11.0, 12.0, 11.0]);
    let blob = Volume::new(
        [N; 3],
        [1.0; 3],
        16,
        (0..N * N * N)
            .map(|i| {
                let (x, y, z) = ((i % N) as f64, ((i / N) % N) as f64, (i / (N * N)) as f64);
                (50_000.0 - k * ((x - c[0]).powi(2) + (y - c[1]).powi(2) + (z - c[2]).powi(2)))
                    as u16
            })
            .collect(),
    )
    .unwrap();
    let m2 = f64::from(precast::extrema::region_bounds(&blob).at([11, 12, 11])[2]);
    assert_eq!(m2, 468.75);
    assert!((m2 / (2.0 * k) - 4.6875).abs() < 1e-12);
    let kr = 30.0;
    let ridge = Volume::new(
        [N; 3],
        [1.0; 3],
        16,
        (0..N * N * N)
            .map(|i| {
                let (x, y) = ((i % N) as f64, ((i / N) % N) as f64);
                (40_000.0 - kr * ((x - 11.0) + 2.0 * (y - 12.0)).powi(2)) as u16
            })
            .collect(),
    )
    .unwrap();
    let m2 = f64::from(precast::extrema::region_bounds(&ridge).at([11, 12, 11])[2]);
    assert_eq!(m2, 1462.5);
    let largest = 2.0 * kr * 5.0;
    let along_rays = 2.0 * kr * 0.5;
    assert!((m2 / largest - 4.875).abs() < 1e-12 && (m2 / along_rays - 48.75).abs() < 1e-12);
}
