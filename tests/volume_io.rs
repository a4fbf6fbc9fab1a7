//! Integration tests for the volume type, the synthetic volumes and the
//! shipped data in `scenes/data` (the raw and MetaImage readers and writers
//! are in `raw_mhd_io.rs`).
//!
//! Bad inputs are written to a fresh folder under `std::env::temp_dir()`;
//! every error test checks both the variant and that the message names the
//! file and the problem. The shipped data is checked against the checksums
//! recorded beside it (`scenes/data/SHA256SUMS`) and the jaw is regenerated
//! from the shipped full CT; no test reads outside the repository.

mod common;
use common::files::{data_dir, pattern};

use precast::formats::mhd;
use precast::formats::read_path;
use precast::volume::{
    checked_voxel_count, constant, jaw_from_headsq, linear_ramp, marschner_lobb,
    marschner_lobb_value, sphere, Volume, VolumeError, JAW_WINDOW, JAW_Z_SIZE, JAW_Z_START,
};

fn assert_invalid(err: VolumeError, needle: &str) {
    match &err {
        VolumeError::Invalid(msg) => assert!(msg.contains(needle), "{msg:?} lacks {needle:?}"),
        other => panic!("expected Invalid containing {needle:?}, got {other:?}"),
    }
}

// ---------------------------------------------------------------- Volume

#[test]
fn volume_new_validates() {
    let ok = Volume::new([2, 1, 1], [1.0, 2.0, 3.0], 8, vec![0, 255]).unwrap();
    assert_eq!(ok.voxel_count(), 2);
    assert_eq!(ok.max_value(), 255.0);
    assert_eq!(ok.min_spacing(), 1.0);
    assert_eq!(ok.min_max(), (0, 255));

    assert_invalid(
        Volume::new([0, 1, 1], [1.0; 3], 8, vec![]).unwrap_err(),
        "zero",
    );
    assert_invalid(
        Volume::new([2, 1, 1], [1.0; 3], 12, vec![0, 0]).unwrap_err(),
        "bits",
    );
    assert_invalid(
        Volume::new([2, 1, 1], [1.0; 3], 8, vec![0]).unwrap_err(),
        "data has 1 values",
    );
    assert_invalid(
        Volume::new([2, 1, 1], [1.0; 3], 8, vec![0, 256]).unwrap_err(),
        "256",
    );
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert_invalid(
            Volume::new([1, 1, 1], [1.0, bad, 1.0], 8, vec![0]).unwrap_err(),
            "spacing",
        );
    }
    assert_eq!(
        Volume::new([1, 1, 1], [1.0; 3], 16, vec![65535])
            .unwrap()
            .max_value(),
        65535.0
    );
}

#[test]
fn voxel_count_limits() {
    assert_eq!(checked_voxel_count([2048, 1024, 1024]).unwrap(), 1 << 31);
    assert_invalid(
        checked_voxel_count([2048, 1024, 1025]).unwrap_err(),
        "exceed",
    );
    assert_invalid(checked_voxel_count([u32::MAX; 3]).unwrap_err(), "exceed");
    assert_invalid(checked_voxel_count([100_000; 3]).unwrap_err(), "exceed");
    assert_invalid(checked_voxel_count([5, 0, 5]).unwrap_err(), "zero");
}

#[test]
fn get_clamps_to_edge() {
    let v = linear_ramp([4, 3, 2], 8, 0, 10.0, 1.0).unwrap();
    assert_eq!(v.get(0, 0, 0), 10.0);
    assert_eq!(v.get(3, 2, 1), 13.0);
    assert_eq!(v.get(-5, 0, 0), 10.0);
    assert_eq!(v.get(99, -1, 7), 13.0);
    assert_eq!(v.get(i64::MIN, i64::MAX, i64::MIN), 10.0);
    let z = linear_ramp([2, 2, 3], 8, 2, 0.0, 5.0).unwrap();
    assert_eq!(z.get(0, 0, 2), 10.0);
    assert_eq!(z.get(0, 0, 100), 10.0);
    assert_eq!(z.get(1, 1, -100), 0.0);
}

#[test]
fn crop_keeps_spacing_and_checks_range() {
    let v = pattern([5, 4, 3], 16, [0.5, 0.25, 2.0]);
    let c = v.crop([1, 2, 1], [3, 2, 2]).unwrap();
    assert_eq!(c.dims, [3, 2, 2]);
    assert_eq!(c.spacing, v.spacing);
    assert_eq!(c.bits, 16);
    for z in 0..2 {
        for y in 0..2 {
            for x in 0..3 {
                assert_eq!(c.get(x, y, z), v.get(x + 1, y + 2, z + 1));
            }
        }
    }
    assert_eq!(v.crop([0; 3], v.dims).unwrap(), v);
    assert_invalid(v.crop([3, 0, 0], [3, 1, 1]).unwrap_err(), "axis 0");
    assert_invalid(v.crop([0, 0, 0], [1, 0, 1]).unwrap_err(), "axis 1");
    assert_invalid(v.crop([0, 0, u32::MAX], [1, 1, 2]).unwrap_err(), "axis 2");
}

#[test]
fn requantize_rounds_and_clamps() {
    let v = Volume::new([6, 1, 1], [1.0; 3], 16, vec![0, 100, 150, 175, 200, 60000]).unwrap();
    let q = v.requantize(100.0, 200.0, 8).unwrap();
    assert_eq!(q.bits, 8);
    // (150-100)/100*255 = 127.5 rounds away from zero; 175 -> 191.25.
    assert_eq!(q.data, vec![0, 0, 128, 191, 255, 255]);
    let back = q.requantize(0.0, 255.0, 16).unwrap();
    assert_eq!(back.data[2], (128.0f64 / 255.0 * 65535.0).round() as u16);
    assert_invalid(v.requantize(5.0, 5.0, 8).unwrap_err(), "hi > lo");
    assert_invalid(v.requantize(5.0, 1.0, 8).unwrap_err(), "hi > lo");
    assert_invalid(v.requantize(f64::NAN, 1.0, 8).unwrap_err(), "hi > lo");
    assert_invalid(v.requantize(0.0, 1.0, 4).unwrap_err(), "bits");
}

#[test]
fn le_bytes_for_upload() {
    let v8 = Volume::new([3, 1, 1], [1.0; 3], 8, vec![1, 2, 255]).unwrap();
    assert_eq!(v8.to_le_bytes(), vec![1, 2, 255]);
    let v16 = Volume::new([2, 1, 1], [1.0; 3], 16, vec![0x1234, 0xabcd]).unwrap();
    assert_eq!(v16.to_le_bytes(), vec![0x34, 0x12, 0xcd, 0xab]);
}

/// The GPU tile layout as documented on `Volume::to_gpu_tiles`, written out
/// again: tiles of 4 columns x (16 / (4 * bytes)) rows, row-major inside,
/// tiles x fastest; every voxel lands once where the shaders look for it and
/// the bytes past the volume's edge are zero.
#[test]
fn gpu_tiles_hold_every_voxel_where_documented() {
    for bits in [8u8, 16] {
        for dims in [[1u32, 1, 1], [5, 7, 3], [8, 4, 2], [9, 2, 4]] {
            let n = (dims[0] * dims[1] * dims[2]) as usize;
            let max = if bits == 8 { 255 } else { 65535 };
            let data: Vec<u16> = (0..n).map(|i| (1 + i * 97 % max) as u16).collect();
            let v = Volume::new(dims, [1.0; 3], bits, data.clone()).unwrap();
            let bytes = usize::from(bits / 8);
            let rows = 16 / (4 * bytes);
            assert_eq!(v.gpu_tile_rows() as usize, rows);
            let [nx, ny, nz] = dims.map(|d| d as usize);
            let (ntx, nty) = (nx.div_ceil(4), ny.div_ceil(rows));
            let tiles = v.to_gpu_tiles();
            assert_eq!(tiles.len(), ntx * nty * nz * 16, "{bits} bits {dims:?}");
            let mut seen = vec![false; tiles.len()];
            for z in 0..nz {
                for y in 0..ny {
                    for x in 0..nx {
                        let tile = (x / 4) + ntx * ((y / rows) + nty * z);
                        let at = tile * 16 + bytes * ((x % 4) + 4 * (y % rows));
                        let mut raw = [0u8; 2];
                        raw[..bytes].copy_from_slice(&tiles[at..at + bytes]);
                        assert_eq!(u16::from_le_bytes(raw), data[x + nx * (y + ny * z)]);
                        seen[at..at + bytes].iter_mut().for_each(|s| *s = true);
                    }
                }
            }
            let stray = tiles
                .iter()
                .zip(&seen)
                .filter(|(&b, &s)| !s && b != 0)
                .count();
            assert_eq!(
                stray, 0,
                "padding bytes must be zero ({bits} bits {dims:?})"
            );
        }
    }
}

// ------------------------------------------------------- synthetic volumes

/// Marschner & Lobb 1994, written out again here independently of the
/// library: -1 + 2i/(n-1) coordinates, f_M = 6, alpha = 0.25.
fn ml_reference(n: u32, i: u32, j: u32, k: u32) -> f64 {
    let pi = std::f64::consts::PI;
    let c = |i: u32| -1.0 + 2.0 * i as f64 / (n - 1) as f64;
    let (x, y, z) = (c(i), c(j), c(k));
    let rho_r = |r: f64| (2.0 * pi * 6.0 * (pi * r / 2.0).cos()).cos();
    (1.0 - (pi * z / 2.0).sin() + 0.25 * (1.0 + rho_r((x * x + y * y).sqrt()))) / (2.0 * 1.25)
}

#[test]
fn marschner_lobb_matches_formula() {
    let v = marschner_lobb(41, 8).unwrap();
    assert_eq!(v.dims, [41; 3]);
    assert_eq!(v.spacing, [1.0; 3]);
    assert_eq!(v.bits, 8);
    // Known closed forms: centre r = 0, z = 0 gives (1 + 0.5) / 2.5 = 0.6.
    assert_eq!(v.get(20, 20, 20), 153.0);
    assert_eq!(v.get(20, 20, 0), 255.0); // z = -1: (2 + 0.5) / 2.5 = 1
    assert_eq!(v.get(20, 20, 40), 51.0); // z = +1: 0.5 / 2.5 = 0.2
    for &(i, j, k) in &[
        (0, 0, 0),
        (40, 40, 40),
        (10, 25, 3),
        (7, 33, 38),
        (31, 2, 19),
        (13, 13, 27),
    ] {
        let expect = (255.0 * ml_reference(41, i, j, k)).round();
        assert_eq!(
            v.get(i as i64, j as i64, k as i64),
            expect,
            "at {i},{j},{k}"
        );
    }
    // The 16-bit sampling agrees with the same reference.
    let w = marschner_lobb(17, 16).unwrap();
    for &(i, j, k) in &[(0, 0, 0), (3, 9, 14), (16, 1, 8)] {
        let expect = (65535.0 * ml_reference(17, i, j, k)).round();
        assert_eq!(w.get(i as i64, j as i64, k as i64), expect);
    }
    // The continuous function against the reference, away from the grid.
    for &(x, y, z) in &[
        (0.3f64, -0.7f64, 0.1f64),
        (-0.99, 0.05, -0.5),
        (0.0, 0.0, 0.77),
    ] {
        let pi = std::f64::consts::PI;
        let r: f64 = (x * x + y * y).sqrt();
        let rho_r = (12.0 * pi * (pi * r / 2.0).cos()).cos();
        let expect = (1.0 - (pi * z / 2.0).sin() + 0.25 * (1.0 + rho_r)) / 2.5;
        assert!((marschner_lobb_value(x, y, z) - expect).abs() < 1e-12);
    }
}

#[test]
fn marschner_lobb_range_and_symmetry() {
    let n = 41;
    let v = marschner_lobb(n, 8).unwrap();
    let (lo, hi) = v.min_max();
    assert!(hi <= 255);
    // The signal really spans the range (not all one value).
    assert!(lo < 10 && hi > 245, "range {lo}..{hi}");
    let last = i64::from(n - 1);
    for k in 0..=last {
        for j in 0..=last {
            for i in 0..=last {
                let a = v.get(i, j, k);
                assert_eq!(a, v.get(last - i, j, k), "x -> -x at {i},{j},{k}");
                assert_eq!(a, v.get(i, last - j, k), "y -> -y at {i},{j},{k}");
                assert_eq!(a, v.get(j, i, k), "x <-> y at {i},{j},{k}");
            }
        }
    }
    // Not symmetric in z: the sin term makes low z bright.
    assert!(v.get(20, 20, 0) > v.get(20, 20, last));
    assert_invalid(marschner_lobb(1, 8).unwrap_err(), "n >= 2");
    assert_invalid(marschner_lobb(8, 12).unwrap_err(), "bits");
    assert_invalid(marschner_lobb(100_000, 8).unwrap_err(), "exceed");
}

#[test]
fn constant_volume() {
    let v = constant([3, 4, 5], 16, 1000).unwrap();
    assert_eq!(v.voxel_count(), 60);
    assert!(v.data.iter().all(|&x| x == 1000));
    assert_eq!(v.min_max(), (1000, 1000));
    assert_eq!(v.spacing, [1.0; 3]);
    assert_eq!(constant([1, 1, 1], 8, 255).unwrap().data, vec![255]);
    assert_invalid(constant([1, 1, 1], 8, 256).unwrap_err(), "256");
    assert_invalid(constant([1, 0, 1], 8, 0).unwrap_err(), "zero");
}

#[test]
fn linear_ramp_volume() {
    for axis in 0..3 {
        let v = linear_ramp([5, 6, 7], 8, axis, 3.0, 2.5).unwrap();
        for z in 0..7i64 {
            for y in 0..6i64 {
                for x in 0..5i64 {
                    let c = [x, y, z][axis] as f64;
                    assert_eq!(v.get(x, y, z), (3.0 + 2.5 * c).round());
                }
            }
        }
    }
    let down = linear_ramp([10, 1, 1], 16, 0, 65535.0, -1000.0).unwrap();
    assert_eq!(down.get(0, 0, 0), 65535.0);
    assert_eq!(down.get(9, 0, 0), 56535.0);
    assert_invalid(
        linear_ramp([10, 1, 1], 8, 0, 0.0, 30.0).unwrap_err(),
        "outside",
    );
    assert_invalid(
        linear_ramp([10, 1, 1], 8, 0, -1.0, 0.0).unwrap_err(),
        "outside",
    );
    assert_invalid(linear_ramp([1, 1, 1], 8, 3, 0.0, 0.0).unwrap_err(), "axis");
    assert_invalid(
        linear_ramp([1, 1, 1], 8, 0, f64::NAN, 0.0).unwrap_err(),
        "finite",
    );
}

#[test]
fn sphere_volume() {
    // Isotropic: centre full, corners empty, half value at the radius.
    let v = sphere([21, 21, 21], [1.0; 3], 8, 6.0, 2.0).unwrap();
    assert_eq!(v.get(10, 10, 10), 255.0);
    assert_eq!(v.get(0, 0, 0), 0.0);
    assert_eq!(v.get(16, 10, 10), 128.0); // dist 6 = radius: round(127.5)
    assert_eq!(v.get(10, 4, 10), 128.0);
    assert_eq!(v.get(10, 10, 17), 64.0); // dist 7: round(255 * 0.25)
                                         // Symmetric about the centre on every axis.
    for (x, y, z) in [(3, 7, 12), (15, 2, 9), (10, 20, 0)] {
        let a = v.get(x, y, z);
        assert_eq!(a, v.get(20 - x, y, z));
        assert_eq!(a, v.get(x, 20 - y, z));
        assert_eq!(a, v.get(x, y, 20 - z));
        assert_eq!(a, v.get(y, x, z));
    }
    // Anisotropic: z spacing 2 reaches the radius in half as many voxels.
    let a = sphere([21, 21, 21], [1.0, 1.0, 2.0], 8, 6.0, 1.0).unwrap();
    assert_eq!(a.spacing, [1.0, 1.0, 2.0]);
    assert_eq!(a.get(16, 10, 10), 128.0);
    assert_eq!(a.get(10, 10, 13), 128.0);
    assert_eq!(a.get(10, 10, 14), 0.0);
    assert_eq!(a.get(10, 10, 12), 255.0);
    // Even dims: the centre lies between voxels.
    let e = sphere([4, 4, 4], [1.0; 3], 16, 10.0, 1.0).unwrap();
    assert!(e.data.iter().all(|&x| x == 65535));
    assert_invalid(
        sphere([4, 4, 4], [1.0; 3], 8, 1.0, 0.0).unwrap_err(),
        "edge",
    );
    assert_invalid(
        sphere([4, 4, 4], [1.0, -1.0, 1.0], 8, 1.0, 1.0).unwrap_err(),
        "spacing",
    );
}

// ----------------------------------------------------------- shipped data

#[test]
fn shipped_full_ct() {
    let path = data_dir().join("headsq_64x64x93_u16le.mhd");
    let v = read_path(&path).unwrap();
    assert_eq!(v.dims, [64, 64, 93]);
    assert_eq!(v.spacing, [3.2, 3.2, 1.5]);
    assert_eq!(v.bits, 16);
    assert_eq!(v.min_max(), (0, 3926));
    // The raw file is the plain little-endian voxel array.
    let bytes = std::fs::read(data_dir().join("headsq_64x64x93_u16le.raw")).unwrap();
    assert_eq!(bytes, v.to_le_bytes());
    // Anatomy sanity: the brightest voxels (teeth, fillings) are in the jaw.
    let teeth_z: Vec<u32> = (0..93u32)
        .filter(|&z| (0..64).any(|y| (0..64).any(|x| v.get(x, y, z as i64) > 3000.0)))
        .collect();
    assert!(teeth_z.iter().filter(|&&z| (41..=71).contains(&z)).count() >= 25);
}

#[test]
fn shipped_jaw_matches_regeneration() {
    let jaw_path = data_dir().join("jaw_64x64x64_u8.mhd");
    let jaw = mhd::read(&jaw_path).unwrap();
    assert_eq!(jaw.dims, [64, 64, 64]);
    assert_eq!(jaw.bits, 8);
    assert_eq!(jaw.spacing, [3.2, 3.2, 1.5]);
    assert_eq!(jaw.min_max(), (0, 255));

    let full = mhd::read(&data_dir().join("headsq_64x64x93_u16le.mhd")).unwrap();
    let regen = jaw_from_headsq(&full).unwrap();
    assert_eq!(regen, jaw);
    // Written with the recorded parameters: slices 29..93, window 0..3926.
    assert_eq!(
        (JAW_Z_START, JAW_Z_SIZE, JAW_WINDOW),
        (29, 64, (0.0, 3926.0))
    );
    let by_hand = full
        .crop([0, 0, 29], [64, 64, 64])
        .unwrap()
        .requantize(0.0, 3926.0, 8)
        .unwrap();
    assert_eq!(by_hand, jaw);
    let bytes = std::fs::read(data_dir().join("jaw_64x64x64_u8.raw")).unwrap();
    assert_eq!(bytes, jaw.to_le_bytes());
    // The crop holds the teeth (above 3000 raw, 195 in 8 bits) and the
    // chin, whose lowest bone is at full-CT slice 89 (jaw slice 60).
    assert!((0..64).any(|y| (0..64).any(|x| jaw.get(x, y, 41 - 29) >= 195.0)));
    assert!((0..32).any(|y| (0..64).any(|x| jaw.get(x, y, 89 - 29) >= 84.0)));
}

/// The sha256 the source CT's provenance records for the joined VTK
/// `headsq/quarter` slices (pyvista/vtk-data at the commit
/// scenes/data/README.md names). Written here, not read from the data folder, so a
/// swapped data file cannot vouch for itself.
const SOURCE_CT_SHA256: &str = "74011a3339b1a56ca85c8c6920a46c0f80bddcc660bd9f78512888e06c496ce3";

fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Every shipped data file has the checksum recorded beside it
/// (`scenes/data/SHA256SUMS`, `sha256sum -c` format, also the README's
/// table), nothing unrecorded ships, and the full CT is the recorded source
/// byte for byte; `shipped_jaw_matches_regeneration` then derives the jaw
/// from that copy. Nothing outside the repository is read.
#[test]
fn shipped_data_matches_recorded_checksums() {
    let sums = std::fs::read_to_string(data_dir().join("SHA256SUMS")).unwrap();
    let readme = std::fs::read_to_string(data_dir().join("README.md")).unwrap();
    let mut listed = Vec::new();
    for line in sums.lines().filter(|l| !l.trim().is_empty()) {
        let (sum, name) = line.split_once("  ").expect("`SUM  NAME` lines");
        let bytes = std::fs::read(data_dir().join(name)).unwrap();
        assert_eq!(sha256_hex(&bytes), sum, "{name} differs from SHA256SUMS");
        assert!(
            readme.contains(&format!("| `{name}` |")) && readme.contains(&format!("`{sum}`")),
            "scenes/data/README.md does not record {name} with sha256 {sum}"
        );
        listed.push(name.to_string());
    }
    for entry in std::fs::read_dir(data_dir()).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().to_string();
        assert!(
            ["README.md", "SHA256SUMS"].contains(&name.as_str()) || listed.contains(&name),
            "scenes/data/{name} ships without a recorded checksum"
        );
    }
    let raw = std::fs::read(data_dir().join("headsq_64x64x93_u16le.raw")).unwrap();
    assert_eq!(
        sha256_hex(&raw),
        SOURCE_CT_SHA256,
        "the full CT is not the recorded source"
    );
    // The checksum is not vacuous: one flipped bit changes it.
    let mut flipped = raw.clone();
    flipped[1000] ^= 1;
    assert_ne!(sha256_hex(&flipped), SOURCE_CT_SHA256);
    let full = mhd::read(&data_dir().join("headsq_64x64x93_u16le.mhd")).unwrap();
    assert_invalid(
        jaw_from_headsq(&constant([64, 64, 64], 16, 0).unwrap()).unwrap_err(),
        "64x64x93",
    );
    let jaw = mhd::read(&data_dir().join("jaw_64x64x64_u8.mhd")).unwrap();
    assert_eq!(jaw_from_headsq(&full).unwrap(), jaw);
}

/// The Shepp-Logan phantom has the tabulated densities (Kak & Slaney's
/// ellipsoids, Yu-Ye-Wang's contrast) and seeded noise that is
/// reproducible and of the asked size.
#[test]
fn shepp_logan_phantom() {
    use precast::volume::{shepp_logan, shepp_logan_value};
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert!(close(shepp_logan_value([0.0, 0.0, 0.0]), 0.2), "brain");
    assert!(close(shepp_logan_value([0.0, 0.9, 0.0]), 1.0), "skull");
    assert!(close(shepp_logan_value([0.0, 0.0, 0.95]), 0.0), "outside");
    // Inside the tilted left ventricle (centre (-0.22, 0, -0.25)).
    assert!(
        close(shepp_logan_value([-0.22, 0.0, -0.25]), 0.0),
        "ventricle"
    );
    assert!(
        close(shepp_logan_value([0.0, 0.1, -0.25]), 0.6),
        "small tumour in the large one"
    );
    let a = shepp_logan(24, 16, 0.01, 7).unwrap();
    assert_eq!(a, shepp_logan(24, 16, 0.01, 7).unwrap(), "seeded");
    assert_ne!(a, shepp_logan(24, 16, 0.01, 8).unwrap(), "the seed matters");
    let clean = shepp_logan(24, 16, 0.0, 7).unwrap();
    // Noise of 1 % of full scale: the RMS difference is about 0.01 * 65535
    // (less where the clamp to [0, 1] cuts it, outside the head).
    let diff: f64 = (0..24i64 * 24 * 24)
        .map(|i| {
            let (x, y, z) = (i % 24, (i / 24) % 24, i / 576);
            (a.get(x, y, z) - clean.get(x, y, z)).powi(2)
        })
        .sum::<f64>()
        / (24.0 * 24.0 * 24.0);
    let rms = diff.sqrt() / 65535.0;
    assert!((0.004..0.012).contains(&rms), "noise RMS {rms}");
    assert!(shepp_logan(1, 8, 0.0, 0).is_err());
    assert!(shepp_logan(8, 8, f64::NAN, 0).is_err());
}
