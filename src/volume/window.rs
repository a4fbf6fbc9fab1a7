//! The value window: how a value `v` of a file or volume maps onto the
//! raw values `0..=max` of a precision (`max = 2^bits - 1`).
//!
//! One formula, `(v - lo) / (hi - lo) * max`, serves everything that maps
//! values: [`super::Volume::requantize`], `formats::FileVolume::to_volume`
//! (voxels, clamped and rounded: [`Window::quantize`]) and a scene's iso and
//! table values (unclamped: [`Window::to_raw`]). Both are the same
//! fraction [`Window::unit`] times `max`, evaluated literally in that order
//! (no precomputed reciprocal or scale), so that the window's ends map
//! exactly to 0 and `max`, an iso value lands on the voxel values it was
//! written for, and an independent implementation of the formula reproduces
//! exact ties such as `1963 / 3926 * 255 = 127.5 -> 128`.

/// The window `[lo, hi]` onto `0..=max`. Unchecked: callers check that `lo`
/// and `hi` are finite with `hi > lo` and word their own errors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Window {
    /// The value that maps to 0.
    pub lo: f64,
    /// The value that maps to `max`.
    pub hi: f64,
    /// The top raw value (`2^bits - 1` for a precision of `bits`).
    pub max: f64,
}

impl Window {
    /// The window `[lo, hi]` onto `0..=max`.
    pub const fn new(lo: f64, hi: f64, max: f64) -> Window {
        Window { lo, hi, max }
    }

    /// Where `v` lies in the window: `(v - lo) / (hi - lo)`, 0 at `lo` and
    /// 1 at `hi`.
    pub fn unit(&self, v: f64) -> f64 {
        (v - self.lo) / (self.hi - self.lo)
    }

    /// The raw value of `v`, neither clamped nor rounded:
    /// `(v - lo) / (hi - lo) * max`.
    pub fn to_raw(&self, v: f64) -> f64 {
        self.unit(v) * self.max
    }

    /// The stored voxel of `v`: `round(clamp((v - lo) / (hi - lo), 0, 1) * max)`
    /// (NaN gives 0; callers that must refuse NaN check first).
    pub fn quantize(&self, v: f64) -> u16 {
        (self.unit(v).clamp(0.0, 1.0) * self.max).round() as u16
    }

    /// The affine inverse of [`Window::to_raw`]: `r / max * (hi - lo) + lo`
    /// (exact at neither end in general; `scene` searches for the value
    /// that maps back).
    pub fn to_physical(&self, r: f64) -> f64 {
        r / self.max * (self.hi - self.lo) + self.lo
    }

    /// Raw units per value unit, `max / (hi - lo)`.
    pub fn scale(&self) -> f64 {
        self.max / (self.hi - self.lo)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic values spread over and beyond a window: its ends, the
    /// voxel values an integer window holds, and SplitMix64 fractions (the
    /// generator of `volume::shepp_logan`), so ties and near-ties come up.
    fn values(w: &Window) -> Vec<f64> {
        let mut state = 0x1234_5678u64;
        let mut next = move || {
            state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        };
        let width = w.hi - w.lo;
        let mut v = vec![w.lo, w.hi, f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
        v.extend((-300..=4300).map(f64::from));
        v.extend((0..20_000).map(|_| w.lo - width + 3.0 * width * next()));
        v
    }

    const WINDOWS: [Window; 6] = [
        Window::new(0.0, 3926.0, 255.0),
        Window::new(0.0, 255.0, 65535.0),
        Window::new(0.0, 65535.0, 255.0),
        Window::new(-1000.0, 2000.0, 65535.0),
        Window::new(-0.1, 0.7, 255.0),
        Window::new(100.0, 200.0, 255.0),
    ];

    /// The call sites each wrote the formula out before sharing it:
    /// `Volume::requantize` and `FileVolume::to_volume` as
    /// `((v - lo) / (hi - lo)).clamp(0, 1) * max` rounded, a scene's value
    /// map as `(v - lo) / width * max` with `width = hi - lo` held. Those
    /// literal forms are the reference: every value, ties included, must
    /// come out bit for bit the same, or shipped scenes would load to other
    /// voxels and iso values to other surfaces.
    #[test]
    fn matches_the_formulas_it_replaces() {
        for w in WINDOWS {
            let (lo, hi, max) = (w.lo, w.hi, w.max);
            let width = hi - lo;
            for v in values(&w) {
                let quantized = (((v - lo) / (hi - lo)).clamp(0.0, 1.0) * max).round() as u16;
                assert_eq!(w.quantize(v), quantized, "{w:?} quantize {v}");
                let raw = (v - lo) / width * max;
                assert_eq!(w.to_raw(v).to_bits(), raw.to_bits(), "{w:?} to_raw {v}");
                let r = v - lo;
                let back = r / max * width + lo;
                assert_eq!(w.to_physical(r).to_bits(), back.to_bits(), "{w:?} {r}");
                // Clamping before or after the scale is the same: a voxel
                // is the rounded raw value held to 0..=max.
                if !v.is_nan() {
                    let held = w.to_raw(v).clamp(0.0, max).round() as u16;
                    assert_eq!(w.quantize(v), held, "{w:?} clamp order {v}");
                }
            }
        }
    }

    /// The ends are exact: `(hi - lo) / (hi - lo)` is 1 and `0 / x` is 0
    /// in IEEE arithmetic, so a window's ends are 0 and the top, and the
    /// tie `1963 / 3926 * 255 = 127.5` rounds away from zero.
    #[test]
    fn ends_and_ties() {
        for w in WINDOWS {
            assert_eq!(w.to_raw(w.lo), 0.0, "{w:?}");
            assert_eq!(w.to_raw(w.hi), w.max, "{w:?}");
            assert_eq!(w.quantize(w.lo), 0, "{w:?}");
            assert_eq!(f64::from(w.quantize(w.hi)), w.max, "{w:?}");
        }
        assert_eq!(WINDOWS[0].to_raw(1963.0), 127.5);
        assert_eq!(WINDOWS[0].quantize(1963.0), 128);
        assert_eq!(WINDOWS[0].quantize(f64::NAN), 0);
    }
}
