//! The proposed method: the voxel-region walk, the RMF on constructed
//! fields, attribute reuse across camera moves, and precision against the
//! paper's claims.

mod common;

use glam::DVec3;
use precast::grid::{ray_box, walk};
use precast::params::{Method, RenderOptions};
use precast::render::{Backend, Renderer};

/// A deterministic xorshift generator (no extra crates).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Walks a ray and checks the segments: they are contiguous and ordered,
/// each positive-length segment's midpoint lies in its voxel region, and
/// their lengths sum to the chord (1e-6). Returns the chord.
fn check_walk(o: DVec3, d: DVec3, dims: [u32; 3]) -> Option<f64> {
    let df = DVec3::new(dims[0] as f64, dims[1] as f64, dims[2] as f64);
    let (t0, t1) = ray_box(o, d, df)?;
    let mut sum = 0.0;
    let mut last = t0;
    let mut prev: Option<[i32; 3]> = None;
    walk(o, d, dims, t0, t1, |c, a, b| {
        assert!(
            (a - last).abs() < 1e-12,
            "segment starts at {a}, previous ended at {last}"
        );
        assert!(b >= a, "negative segment {a}..{b}");
        for k in 0..3 {
            assert!(
                c[k] >= 0 && c[k] < dims[k] as i32,
                "voxel {c:?} outside the volume"
            );
        }
        if let Some(p) = prev {
            // Consecutive regions share a face, edge or corner.
            assert!(
                (0..3).all(|k| (c[k] - p[k]).abs() <= 1) && c != p,
                "jump {p:?} -> {c:?}"
            );
        }
        if b - a > 1e-9 {
            let m = o + d * (0.5 * (a + b));
            for k in 0..3 {
                assert!(
                    (m[k] - c[k] as f64).abs() <= 0.5 + 1e-9,
                    "midpoint {m:?} not in region {c:?}"
                );
            }
        }
        sum += b - a;
        last = b;
        prev = Some(c);
    });
    assert!(
        (sum - (t1 - t0)).abs() < 1e-6,
        "segments sum to {sum}, chord {}",
        t1 - t0
    );
    assert!(
        (last - t1).abs() < 1e-12,
        "walk stopped at {last}, chord ends at {t1}"
    );
    Some(t1 - t0)
}

/// DDA: random rays and the degenerate ones (axis-aligned, through edges
/// and corners, starting inside, missing).
#[test]
fn dda_segments_sum_to_the_chord() {
    let dims = [7u32, 5, 9];
    let mut rng = Rng(0x9e3779b97f4a7c15);
    let mut hits = 0;
    for _ in 0..20000 {
        let o = DVec3::new(
            rng.next() * 30.0 - 12.0,
            rng.next() * 30.0 - 12.0,
            rng.next() * 30.0 - 12.0,
        );
        // Aim at a random point of the box most of the time, so most rays hit.
        let aim = DVec3::new(
            rng.next() * 8.0 - 0.5,
            rng.next() * 6.0 - 0.5,
            rng.next() * 10.0 - 0.5,
        );
        let d = if rng.next() < 0.8 {
            (aim - o).normalize()
        } else {
            DVec3::new(rng.next() - 0.5, rng.next() - 0.5, rng.next() - 0.5).normalize()
        };
        hits += check_walk(o, d, dims).is_some() as u32;
    }
    assert!(hits > 10000, "too few random rays hit ({hits})");
    // Axis-aligned through voxel centres and exactly along region faces/edges.
    for (o, d) in [
        (DVec3::new(-3.0, 2.0, 4.0), DVec3::X),
        (DVec3::new(3.0, -3.0, 4.0), DVec3::Y),
        (DVec3::new(3.0, 2.0, 20.0), -DVec3::Z),
        (DVec3::new(-3.0, 1.5, 4.0), DVec3::X), // along a face
        (DVec3::new(-3.0, 1.5, 3.5), DVec3::X), // along an edge
        (DVec3::new(-1.5, -1.5, -1.5), DVec3::ONE.normalize()), // through corners
        (DVec3::new(-0.5, -0.5, -0.5), DVec3::ONE.normalize()), // entering at a corner
        (
            DVec3::new(3.0, 2.0, 4.0),
            DVec3::new(0.3, -0.2, 0.9).normalize(),
        ), // starts inside
        (
            DVec3::new(3.5, 2.5, 4.5),
            DVec3::new(1.0, 1.0, 0.0).normalize(),
        ), // inside, on corners
    ] {
        assert!(check_walk(o, d, dims).is_some(), "ray {o:?} {d:?} must hit");
    }
    // Rays that miss: parallel outside, pointing away, grazing past.
    for (o, d) in [
        (DVec3::new(-3.0, 9.0, 4.0), DVec3::X),
        (DVec3::new(-3.0, 2.0, 4.0), -DVec3::X),
        (
            DVec3::new(-20.0, -20.0, 4.0),
            DVec3::new(1.0, -1.0, 0.0).normalize(),
        ),
    ] {
        assert!(
            check_walk(o, d, dims).is_none(),
            "ray {o:?} {d:?} must miss"
        );
    }
}

fn small(method: Method, eb: f64, size: u32) -> RenderOptions {
    RenderOptions {
        method,
        eb,
        width: size,
        height: size,
        ..RenderOptions::default()
    }
}

/// An 8^3 field of constant value 90 seen along -z, with one iso surface at
/// `iso` (opacity 0.5, thickness 1).
fn constant_field(iso: f64) -> precast::scene::Scene {
    common::parse(&format!(
        "[volume]\nkind = \"constant\"\ndims = [8, 8, 8]\nbits = 8\nvalue = 90\n\
         [camera]\nprojection = \"orthographic\"\neye = [0.0, 0.0, 30.0]\nup = [0.0, 1.0, 0.0]\nheight = 10.0\n\
         [[iso]]\nvalue = {iso:.1}\nopacity = 0.5\nthickness = 1.0\n"
    ))
}

/// RMF on constructed fields (CPU and GPU): a constant field is (SC)R
/// everywhere; in the ramp, the regions whose tau/sigma vary, and their
/// neighbours, are R(SC); empty regions far from the surface are (SC)R.
#[test]
fn rmf_on_constant_and_ramp_fields() {
    let ctx = common::ctx();
    let constant = constant_field(90.5);
    let ramp = common::parse(
        "[volume]\nkind = \"ramp\"\ndims = [16, 8, 8]\nbits = 8\naxis = 0\noffset = 20.0\nslope = 12.0\n\
         [camera]\nprojection = \"orthographic\"\neye = [0.0, 0.0, 30.0]\nup = [0.0, 1.0, 0.0]\nheight = 10.0\n\
         [[iso]]\nvalue = 110.5\nopacity = 0.6\nthickness = 2.0\n",
    );
    let o = small(Method::Adaptive, 1.0, 8);
    for (scene, name) in [(&constant, "constant"), (&ramp, "ramp")] {
        let cpu = precast::cpu::attributes::compute(
            scene.volume.whole().unwrap(),
            &scene.transfer,
            &o,
            true,
        );
        let mut g = precast::gpu::GpuRenderer::new(&ctx, &scene.volume).unwrap();
        let gpu = g
            .read_attributes(&scene.camera, &scene.transfer, &o)
            .unwrap();
        let diffs: Vec<String> = (0..cpu.attr.len())
            .filter(|&i| cpu.attr[i] != gpu.attr[i])
            .map(|i| {
                format!(
                    "voxel {i}: cpu {:#x} gpu {:#x} (tau {} vs {}, sigma {} vs {})",
                    cpu.attr[i],
                    gpu.attr[i],
                    cpu.voxels.tau[i],
                    gpu.tau[i],
                    cpu.voxels.sigma[i],
                    gpu.sigma[i]
                )
            })
            .collect();
        assert!(
            diffs.is_empty(),
            "{name}: GPU and CPU attributes differ at {} voxels:\n{}",
            diffs.len(),
            diffs[..diffs.len().min(10)].join("\n")
        );
        let nx = scene.volume.dims()[0];
        for (i, &a) in cpu.attr.iter().enumerate() {
            let (scr, _) = precast::attributes::unpack_attribute(a);
            let x = i as u32 % nx;
            if name == "constant" {
                assert!(scr, "constant field: voxel {i} must be (SC)R");
            } else {
                // Band |f - 110.5| <= 24 <=> x in [5.54, 9.54]: voxel centres 6..=9
                // carry sigma > 0, regions 5 and 10 are constant (zero) but
                // interpolate them (support condition), the rest is empty.
                let want_rsc = (5..=10).contains(&x);
                assert_eq!(
                    !scr, want_rsc,
                    "ramp: voxel column x = {x}: RMF (SC)R = {scr}"
                );
            }
        }
    }
    common::assert_validation_clean(&ctx);
}

/// The RMF support pass counts the (SC)R regions that hold something, and
/// the ray caster variant for "all (SC)R regions empty" (no (SC)R sampling
/// path) is chosen only when the count is 0 and gives the same image, bit for
/// bit, as the general variant: on the shipped scenes every (SC)R region is
/// empty; in a constant field sitting exactly on its iso value every region
/// is (SC)R and opaque.
#[test]
fn empty_scr_variant_is_exact_and_chosen_by_the_count() {
    let ctx = common::ctx();
    let on_iso = constant_field(90.0);
    let o = small(Method::Adaptive, 1.0, 8);
    let mut g = precast::gpu::GpuRenderer::new(&ctx, &on_iso.volume).unwrap();
    g.render(&on_iso.camera, &on_iso.transfer, &o).unwrap();
    assert_eq!(
        g.nonempty_scr_regions(),
        Some(512),
        "8^3 opaque (SC)R regions"
    );
    for name in ["marschner.toml", "jaw.toml"] {
        let scene = common::shipped(name);
        let o = small(Method::Adaptive, 1.0, 48);
        let mut g = precast::gpu::GpuRenderer::new(&ctx, &scene.volume).unwrap();
        let fast = g.render(&scene.camera, &scene.transfer, &o).unwrap();
        assert_eq!(g.nonempty_scr_regions(), Some(0), "{name}");
        g.knobs_mut().general_adaptive = true;
        let general = g.render(&scene.camera, &scene.transfer, &o).unwrap();
        assert!(general.stats.attributes_reused, "{name}: same attributes");
        assert_eq!(fast.stats.samples, general.stats.samples, "{name}");
        assert_eq!(fast.stats.segments, general.stats.segments, "{name}");
        let diff = fast
            .image
            .data
            .iter()
            .zip(&general.image.data)
            .filter(|(a, b)| a.to_bits() != b.to_bits())
            .count();
        assert_eq!(diff, 0, "{name}: pixels differing between the variants");
    }
    common::assert_validation_clean(&ctx);
}

/// Attributes depend on everything but the view: camera moves reuse them,
/// a change of E_b, bits or classification recomputes them (counted).
#[test]
fn attributes_are_reused_across_camera_moves() {
    let ctx = common::ctx();
    let mut scene = common::shipped("marschner.toml");
    let mut r = Renderer::new(&scene, Backend::Gpu, Some(ctx.clone())).unwrap();
    let o = small(Method::Adaptive, 1.0, 16);
    for k in 0..4 {
        scene.camera.eye = DVec3::new(40.0 * (k as f64).cos(), 40.0 * (k as f64).sin(), 30.0);
        let out = r.render(&scene.camera, &o).unwrap();
        assert_eq!(out.stats.attributes_reused, k > 0);
    }
    assert_eq!(
        r.attribute_passes(),
        1,
        "camera moves must not rerun the attribute pass"
    );
    // The precision is applied at render time: E_b, the RRL bits and a
    // pixel budget never rerun the pass; the per-pixel mode's other error
    // model does, once.
    for (eb, bits, pixel, passes) in [
        (2.0, 3, None, 1),
        (2.0, 2, None, 1),
        (0.0, 7, None, 1),
        (2.0, 2, Some(1.0), 2),
        (2.0, 2, Some(0.25), 2),
        (5.0, 1, None, 3),
        (5.0, 1, Some(2.0), 4),
    ] {
        let out = r
            .render(
                &scene.camera,
                &RenderOptions {
                    eb,
                    bits,
                    pixel_error: pixel,
                    ..o.clone()
                },
            )
            .unwrap();
        assert_eq!(
            r.attribute_passes(),
            passes,
            "E_b {eb}, {bits} bits, pixel budget {pixel:?}"
        );
        assert!(out.stats.samples > 0);
    }
    let mut tf = scene.transfer.clone();
    tf.surfaces[0].value += 10.0;
    r.set_transfer(tf);
    r.render(
        &scene.camera,
        &RenderOptions {
            bits: 2,
            eb: 2.0,
            ..o.clone()
        },
    )
    .unwrap();
    assert_eq!(
        r.attribute_passes(),
        5,
        "a transfer-function change reruns the pass"
    );
    // (SC)R after the adaptive method reuses the same voxel tau/sigma.
    r.render(
        &scene.camera,
        &RenderOptions {
            method: Method::Scr,
            bits: 2,
            eb: 2.0,
            ..o.clone()
        },
    )
    .unwrap();
    assert_eq!(r.attribute_passes(), 5);
    common::assert_validation_clean(&ctx);
}

/// Precision behaves as the paper says (Sec. 5.2-5.3): against the
/// step-0.01 R(SC) reference, RMS falls as E_b goes 10, 5, 2, 1, 0.5, 0, and
/// E_b = 0 with 3 bits is equivalent to the reference (RMS below 1 gray
/// level, the paper's criterion).
///
/// It is compared with R(SC) at step 1/8 rather than 0.1: with 3 bits the top
/// RRL is 7 and Eq. 12 gives h = t_s / ceil(sqrt(t_s^3 2^7)), i.e. 0.083 for a
/// one-voxel segment but 0.125 for a half-voxel one, so on real rays (mean
/// segment ~0.6 voxel) E_b = 0 lands between R(SC) at 0.1 and at 1/8 (see
/// the tables of docs/results/README.md). Step 1/8 is what Eq. 12
/// guarantees for every segment of at least half a voxel.
#[test]
fn precision_follows_the_error_bound() {
    let ctx = common::ctx();
    for (name, size) in [("marschner.toml", 64u32), ("jaw.toml", 64)] {
        let s = common::shipped(name);
        let mut r = Renderer::new(&s, Backend::Gpu, Some(ctx.clone())).unwrap();
        let o = |m, step, eb| RenderOptions {
            method: m,
            step,
            eb,
            bits: 3,
            width: size,
            height: size,
            ..s.render.clone()
        };
        let reference = r
            .render(&s.camera, &o(Method::Rsc, 0.01, 0.0))
            .unwrap()
            .image;
        let rsc = r
            .render(&s.camera, &o(Method::Rsc, 0.125, 0.0))
            .unwrap()
            .image;
        let rsc_f = common::rms_f(&rsc, &reference);
        let mut prev = f64::INFINITY;
        for eb in [10.0, 5.0, 2.0, 1.0, 0.5, 0.0] {
            let img = r
                .render(&s.camera, &o(Method::Adaptive, 0.1, eb))
                .unwrap()
                .image;
            let (rms, _) = common::diff_u8(&img, &reference);
            let rf = common::rms_f(&img, &reference);
            eprintln!(
                "{name}: E_b {eb}: RMS {rms:.4} (float {rf:.4}); R(SC) 1/8: float {rsc_f:.4}"
            );
            assert!(
                rms < prev,
                "{name}: RMS must fall as E_b falls: E_b {eb} gives {rms}, previous {prev}"
            );
            prev = rms;
            if eb == 0.0 {
                assert!(
                    rms < 1.0,
                    "{name}: E_b 0 must be equivalent to the reference (RMS {rms})"
                );
                assert!(
                    rf <= rsc_f,
                    "{name}: E_b 0 (float RMS {rf}) less accurate than R(SC) 1/8 ({rsc_f})"
                );
            }
        }
    }
    common::assert_validation_clean(&ctx);
}

/// Bad adaptive options are refused with a message naming them.
#[test]
fn bad_adaptive_options_are_refused() {
    for (o, needle) in [
        (
            RenderOptions {
                eb: -1.0,
                ..RenderOptions::default()
            },
            "error bound",
        ),
        (
            RenderOptions {
                eb: f64::NAN,
                ..RenderOptions::default()
            },
            "error bound",
        ),
        (
            RenderOptions {
                bits: 0,
                ..RenderOptions::default()
            },
            "RRL bits",
        ),
        (
            RenderOptions {
                bits: 8,
                ..RenderOptions::default()
            },
            "RRL bits",
        ),
        (
            RenderOptions {
                rmf_tolerance: -0.5,
                ..RenderOptions::default()
            },
            "RMF tolerance",
        ),
    ] {
        let e = o.validate().unwrap_err();
        assert!(e.contains(needle), "{e}");
    }
}

/// The attribute pass's "far from every surface" skip is exact: on random
/// voxel blocks, an iso value just outside the bound of
/// `attributes::far_from_surfaces` gives sigma = 0 at all 64 sub-samples,
/// however steep or rough the block (so skipping them changes nothing).
#[test]
fn far_from_surfaces_bound_is_safe() {
    let mut rng = Rng(0x2545f4914f6cdd1d);
    for trial in 0..300 {
        let data: Vec<u16> = (0..7 * 7 * 7)
            .map(|_| 40 + (rng.next() * 60.0) as u16)
            .collect();
        let spacing = if trial % 2 == 0 {
            [1.0, 1.0, 1.0]
        } else {
            [1.0, 1.7, 2.5]
        };
        let vol = precast::volume::Volume::new([7, 7, 7], spacing, 8, data).unwrap();
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for z in 1..=5 {
            for y in 1..=5 {
                for x in 1..=5 {
                    lo = lo.min(vol.get(x, y, z));
                    hi = hi.max(vol.get(x, y, z));
                }
            }
        }
        let r = 0.5 + 2.0 * rng.next();
        let m = (precast::layout::FAR_VALUE_MARGIN as f64
            + precast::layout::FAR_GRADIENT_MARGIN as f64 * r)
            * (hi - lo);
        let value = if trial % 3 == 0 {
            lo - m * 1.0001
        } else {
            hi + m * 1.0001
        };
        let iso = precast::transfer::IsoSurface {
            value,
            opacity: 1.0,
            thickness: r,
        };
        assert!(precast::attributes::far_from_surfaces(lo, hi, &[iso]));
        let mut scene = common::shipped("marschner.toml");
        scene.transfer.surfaces = vec![iso];
        let grid = precast::grid::Grid::new(vol.dims, vol.spacing);
        for k in 0..4 {
            for j in 0..4 {
                for i in 0..4 {
                    let o = |q| precast::attributes::sample_offset(q);
                    let p = DVec3::new(3.0 + o(i), 3.0 + o(j), 3.0 + o(k));
                    let (_, sigma) =
                        precast::cpu::sample::sample_rsc(&vol, &grid, &scene.transfer, p);
                    assert_eq!(sigma, 0.0, "trial {trial}: opacity at {p:?}");
                }
            }
        }
    }
}
