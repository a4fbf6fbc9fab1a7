//! Synthetic volumes whose exact answer is known analytically (the
//! Marschner-Lobb signal, the Shepp-Logan phantom, constants, ramps and
//! balls), for tests and image-quality comparisons, and the one derivation
//! of a shipped data set from a full scan (the "Jaw" crop).
//!
//! Each is built through [`from_fn`], which checks every value against the
//! precision before narrowing it, so a bad parameter is an error, never a
//! wrapped voxel.

use super::{check_spacing, checked_voxel_count, max_raw, Volume, VolumeError};

/// Builds a volume by evaluating `f(x, y, z) -> raw value` (already
/// rounded) at every voxel, rejecting any value outside `0..=2^bits - 1`
/// (or NaN) before it is narrowed to `u16`.
fn from_fn(
    dims: [u32; 3],
    spacing: [f64; 3],
    bits: u8,
    mut f: impl FnMut(u32, u32, u32) -> f64,
) -> Result<Volume, VolumeError> {
    let count = checked_voxel_count(dims)?;
    check_spacing(spacing)?;
    let max = f64::from(max_raw(bits)?);
    let mut data = Vec::with_capacity(count as usize);
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                let v = f(x, y, z);
                // `!(..)` also catches NaN.
                if !(0.0..=max).contains(&v) {
                    return Err(VolumeError::Invalid(format!(
                        "value {v} at voxel ({x}, {y}, {z}) is outside 0..={max}"
                    )));
                }
                data.push(v as u16);
            }
        }
    }
    Volume::new(dims, spacing, bits, data)
}

/// Frequency `f_M` of the Marschner & Lobb test signal.
pub const MARSCHNER_LOBB_FM: f64 = 6.0;
/// Modulation depth `alpha` of the Marschner & Lobb test signal.
pub const MARSCHNER_LOBB_ALPHA: f64 = 0.25;

/// The continuous Marschner & Lobb test function (S. R. Marschner and
/// R. J. Lobb, "An Evaluation of Reconstruction Filters for Volume
/// Rendering", IEEE Visualization 1994), with `f_M = 6`, `alpha = 0.25`:
///
/// `rho(x,y,z) = (1 - sin(pi z / 2) + alpha (1 + rho_r(sqrt(x^2 + y^2)))) / (2 (1 + alpha))`,
/// `rho_r(r) = cos(2 pi f_M cos(pi r / 2))`.
///
/// On `[-1, 1]^3` its values lie in `[0, 1]`. Most of its energy is near the
/// Nyquist limit of a 41^3 sampling, which is what makes it a hard test of
/// reconstruction filters.
pub fn marschner_lobb_value(x: f64, y: f64, z: f64) -> f64 {
    use std::f64::consts::PI;
    let (fm, alpha) = (MARSCHNER_LOBB_FM, MARSCHNER_LOBB_ALPHA);
    let r = (x * x + y * y).sqrt();
    let rho_r = (2.0 * PI * fm * (PI * r / 2.0).cos()).cos();
    (1.0 - (PI * z / 2.0).sin() + alpha * (1.0 + rho_r)) / (2.0 * (1.0 + alpha))
}

/// Samples [`marschner_lobb_value`] on `n^3` points spanning `[-1, 1]^3`
/// inclusive (`x_i = -1 + 2 i / (n - 1)`), quantized as
/// `round(rho * (2^bits - 1))`, spacing 1 on every axis. The paper's standard
/// sampling is `n = 41`. Errors if `n < 2`, `n^3` is too large, or `bits` is
/// not 8 or 16.
pub fn marschner_lobb(n: u32, bits: u8) -> Result<Volume, VolumeError> {
    if n < 2 {
        return Err(VolumeError::Invalid(format!(
            "Marschner-Lobb needs n >= 2 samples per axis, got {n}"
        )));
    }
    let max = f64::from(max_raw(bits)?);
    // -1 + 2i/(n-1), written as (2i - (n-1)) / (n-1) so that the exact
    // integer numerator makes x_{n-1-i} == -x_i bit for bit: the sampled
    // volume is then exactly symmetric under x -> -x and x <-> y.
    let coord = |i: u32| (2.0 * f64::from(i) - f64::from(n - 1)) / f64::from(n - 1);
    from_fn([n; 3], [1.0; 3], bits, |x, y, z| {
        // Clamp guards against rounding a hair outside [0, 1].
        let rho = marschner_lobb_value(coord(x), coord(y), coord(z)).clamp(0.0, 1.0);
        (rho * max).round()
    })
}

/// The 3D Shepp-Logan head phantom: ten ellipsoids (half axes a, b, c,
/// centre, rotation phi about z, density A added where a point is inside)
/// as tabulated by Kak & Slaney, *Principles of Computerized Tomographic
/// Imaging* (1988), p. 102, with the higher-contrast densities of Yu, Ye &
/// Wang (SPIE 5535, 2004): 1.0 for the skull, 0.2 for the brain, ventricles
/// and tumours between 0 and 0.4.
const SHEPP_LOGAN: [([f64; 3], [f64; 3], f64, f64); 10] = [
    ([0.6900, 0.920, 0.900], [0.000, 0.000, 0.000], 0.0, 1.0),
    ([0.6624, 0.874, 0.880], [0.000, 0.000, 0.000], 0.0, -0.8),
    ([0.4100, 0.160, 0.210], [-0.220, 0.000, -0.250], 108.0, -0.2),
    ([0.3100, 0.110, 0.220], [0.220, 0.000, -0.250], 72.0, -0.2),
    ([0.2100, 0.250, 0.500], [0.000, 0.350, -0.250], 0.0, 0.2),
    ([0.0460, 0.046, 0.046], [0.000, 0.100, -0.250], 0.0, 0.2),
    ([0.0460, 0.023, 0.020], [-0.080, -0.650, -0.250], 0.0, 0.1),
    ([0.0460, 0.023, 0.020], [0.060, -0.650, -0.250], 90.0, 0.1),
    ([0.0560, 0.040, 0.100], [0.060, -0.105, 0.625], 90.0, 0.2),
    ([0.0560, 0.056, 0.100], [0.000, 0.100, 0.625], 0.0, -0.2),
];

/// The phantom's density at (x, y, z) in [-1, 1]^3 (sum over the
/// ellipsoids containing the point).
pub fn shepp_logan_value(p: [f64; 3]) -> f64 {
    SHEPP_LOGAN
        .iter()
        .filter(|(axes, c, phi, _)| {
            let (s, k) = phi.to_radians().sin_cos();
            let (dx, dy, dz) = (p[0] - c[0], p[1] - c[1], p[2] - c[2]);
            // Into the ellipsoid's frame: rotate by -phi about z.
            let (u, v) = (k * dx + s * dy, -s * dx + k * dy);
            (u / axes[0]).powi(2) + (v / axes[1]).powi(2) + (dz / axes[2]).powi(2) <= 1.0
        })
        .map(|e| e.3)
        .sum()
}

/// The Shepp-Logan phantom sampled at `n`^3 points over [-1, 1]^3 (spacing
/// 1), density [0, 1] mapped onto `bits` bits, with seeded noise of
/// standard deviation `noise` (in density units: a CT's quantum noise;
/// SplitMix64 and Box-Muller, so the volume is the same everywhere for a
/// `seed`), clamped to the range.
pub fn shepp_logan(n: u32, bits: u8, noise: f64, seed: u64) -> Result<Volume, VolumeError> {
    if n < 2 {
        return Err(VolumeError::Invalid(format!(
            "the Shepp-Logan phantom needs n >= 2 samples per axis, got {n}"
        )));
    }
    if !(noise.is_finite() && noise >= 0.0) {
        return Err(VolumeError::Invalid(format!(
            "the phantom's noise must be a finite number >= 0, got {noise}"
        )));
    }
    let max = f64::from(max_raw(bits)?);
    let coord = |i: u32| (2.0 * f64::from(i) - f64::from(n - 1)) / f64::from(n - 1);
    let mut state = seed;
    let mut uniform = move || {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        (((z ^ (z >> 31)) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    from_fn([n; 3], [1.0; 3], bits, |x, y, z| {
        // The phantom's z axis runs from the crown (+1) down.
        let rho = shepp_logan_value([coord(x), coord(y), coord(z)]);
        let g = if noise > 0.0 {
            let (u1, u2) = (uniform(), uniform());
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        } else {
            0.0
        };
        ((rho + noise * g).clamp(0.0, 1.0) * max).round()
    })
}

/// A volume of `dims` (spacing 1) where every voxel is `value`. Errors if
/// `value >= 2^bits` or the dims are invalid.
pub fn constant(dims: [u32; 3], bits: u8, value: u16) -> Result<Volume, VolumeError> {
    from_fn(dims, [1.0; 3], bits, |_, _, _| f64::from(value))
}

/// A linear ramp along `axis` (0 = x, 1 = y, 2 = z), spacing 1:
/// `value(i, j, k) = round(offset + slope * coord[axis])` where `coord` is the
/// voxel index. Errors if `axis > 2`, `offset` or `slope` is not finite, or
/// any value leaves `0..=2^bits - 1`.
pub fn linear_ramp(
    dims: [u32; 3],
    bits: u8,
    axis: usize,
    offset: f64,
    slope: f64,
) -> Result<Volume, VolumeError> {
    if axis > 2 {
        return Err(VolumeError::Invalid(format!(
            "ramp axis must be 0, 1 or 2, got {axis}"
        )));
    }
    if !(offset.is_finite() && slope.is_finite()) {
        return Err(VolumeError::Invalid(format!(
            "ramp offset {offset} and slope {slope} must be finite"
        )));
    }
    from_fn(dims, [1.0; 3], bits, |x, y, z| {
        (offset + slope * f64::from([x, y, z][axis])).round()
    })
}

/// A soft-edged ball, for anisotropy tests:
/// `value = round(max * clamp(0.5 + (radius - dist) / (2 edge), 0, 1))`,
/// where `max = 2^bits - 1` and `dist` is the world-space (spacing-scaled)
/// distance of the voxel centre from the volume centre, the point midway
/// between the first and last voxel centres. The value crosses `max / 2` at
/// `dist == radius` and ramps linearly over a shell `edge` thick.
/// Errors unless `radius` is finite and `edge` is finite and `> 0`.
pub fn sphere(
    dims: [u32; 3],
    spacing: [f64; 3],
    bits: u8,
    radius: f64,
    edge: f64,
) -> Result<Volume, VolumeError> {
    if !(radius.is_finite() && edge.is_finite() && edge > 0.0) {
        return Err(VolumeError::Invalid(format!(
            "sphere radius {radius} must be finite and edge {edge} finite and > 0"
        )));
    }
    let max = f64::from(max_raw(bits)?);
    let centre = [0, 1, 2].map(|a| f64::from(dims[a].saturating_sub(1)) / 2.0);
    from_fn(dims, spacing, bits, |x, y, z| {
        let d2: f64 = [x, y, z]
            .iter()
            .enumerate()
            .map(|(a, &i)| ((f64::from(i) - centre[a]) * spacing[a]).powi(2))
            .sum();
        let t = 0.5 + (radius - d2.sqrt()) / (2.0 * edge);
        (max * t.clamp(0.0, 1.0)).round()
    })
}

/// First slice (z index) of the shipped "Jaw" crop within
/// `headsq_64x64x93_u16le.raw`; see `scenes/data/README.md` for the reasoning.
pub const JAW_Z_START: u32 = 29;
/// Number of slices in the "Jaw" crop (the paper's Jaw is 64^3).
pub const JAW_Z_SIZE: u32 = 64;
/// Raw window `[lo, hi]` mapped onto 0..=255 for the "Jaw" crop.
pub const JAW_WINDOW: (f64, f64) = (0.0, 3926.0);

/// Crops `[start, start + size)` and then [`Volume::requantize`]s the window
/// `[lo, hi]` to `bits`: the one operation used to derive a shipped,
/// lower-precision data set from a full scan.
pub fn crop_requantize(
    vol: &Volume,
    start: [u32; 3],
    size: [u32; 3],
    window: (f64, f64),
    bits: u8,
) -> Result<Volume, VolumeError> {
    vol.crop(start, size)?.requantize(window.0, window.1, bits)
}

/// Derives the shipped 64^3 8-bit "Jaw" from the full
/// `headsq_64x64x93_u16le` CT: slices `JAW_Z_START .. JAW_Z_START + 64` with x
/// and y whole, window [`JAW_WINDOW`] to 8 bits. Errors if `full` is not a
/// 64x64x93 16-bit volume.
pub fn jaw_from_headsq(full: &Volume) -> Result<Volume, VolumeError> {
    if full.dims != [64, 64, 93] || full.bits != 16 {
        return Err(VolumeError::Invalid(format!(
            "expected the 64x64x93 16-bit headsq CT, got {}x{}x{} at {} bits",
            full.dims[0], full.dims[1], full.dims[2], full.bits
        )));
    }
    crop_requantize(
        full,
        [0, 0, JAW_Z_START],
        [64, 64, JAW_Z_SIZE],
        JAW_WINDOW,
        8,
    )
}
