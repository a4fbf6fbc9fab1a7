//! Rendering again in smaller bricks when the driver's loop limit cut
//! rays short (llvmpipe stops a shader loop after 65535 iterations, which
//! a ray of R(SC) at a fine step through a long chord can reach). The
//! casters flag such rays (`render::check_loop_limit`); a render with
//! any is rendered again in bricks of half the edge of the attempt that
//! was cut, ghost layers aside, whose dispatches each take only the
//! samples inside one brick. Bricks composite exactly, so the image is
//! the one an uncut render would give.

use super::*;

/// The smallest brick edge (voxels, ghost layers included) a render
/// retried for the driver's loop limit is cut to; a render still cut
/// short there is an error.
pub const MIN_LOOP_BRICK_EDGE: u32 = 32;

/// The brick edge a retry asks for after an attempt whose longest voxel
/// box was `tried` (with `ghosts` ghost voxels per axis): half its inner
/// edge, rounded up, plus the ghosts, and at least `min_edge`.
fn halved_edge(tried: u32, ghosts: u32, min_edge: u32) -> u32 {
    ((tried.max(ghosts + 1) - ghosts).div_ceil(2) + ghosts).max(min_edge)
}

impl GpuRenderer {
    /// `first`, or while it is cut short by the driver's loop limit, the
    /// render again in bricks of half the edge of the attempt that was cut
    /// (the whole volume's, or a bricked render's longest box, so that no
    /// retry replans the bricks just cut), down to the knobs' smallest
    /// edge ([`MIN_LOOP_BRICK_EDGE`]: a brick that long has a chord of at
    /// most 55 voxels, 55400 samples of R(SC) at its finest step, 0.001
    /// voxel). The result notes each cut attempt's edge; its wall time
    /// counts from `start`, the cut renders included.
    pub(super) fn retry_loop_limit(
        &mut self,
        first: GpuResult<Rendered>,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
        start: Instant,
    ) -> GpuResult<Rendered> {
        let ghosts = 2 * crate::layout::GHOST;
        let whole = self.grid.dims.into_iter().max().unwrap_or(1) + ghosts;
        let min_edge = self.knobs.min_loop_brick_edge;
        let mut cuts = Vec::new();
        let mut out = first;
        // (A projection under a pixel budget renders whole only: the
        // driver's limit is then its error.)
        let whole_only = opts.blend.projects() && opts.pixel_error.is_some();
        while !whole_only && matches!(out, Err(GpuError::LoopLimit { .. })) {
            let tried = self.last_box_edge.take().unwrap_or(whole);
            cuts.push(tried);
            if tried <= min_edge {
                break;
            }
            self.max_brick_edge = Some(halved_edge(tried, ghosts, min_edge));
            out = self.render_bricked(camera, tf, opts).map(|mut r| {
                // The wall time includes the renders the limit cut short.
                r.stats.wall_ms = start.elapsed().as_secs_f64() * 1e3;
                r
            });
        }
        if let Ok(r) = &mut out {
            r.stats.loop_limit_cuts = cuts;
        }
        self.last_box_edge = None;
        self.max_brick_edge = None;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_retry_halves_the_inner_edge_down_to_the_least() {
        // 64 voxels inside 2 + 2 ghosts: 32 inside, the ghosts again.
        assert_eq!(halved_edge(68, 4, 8), 36);
        // An odd inner edge rounds up (no voxel is left out of a brick).
        assert_eq!(halved_edge(69, 4, 8), 37);
        // Never below the least edge, which then ends the retries.
        assert_eq!(halved_edge(36, 4, 32), 32);
        // An edge of ghosts alone still leaves one voxel inside.
        assert_eq!(halved_edge(3, 4, 1), 5);
    }
}
