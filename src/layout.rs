//! Single definition of the constants that Rust and GLSL share.
//!
//! This file is the module `params::layout` (re-exported as
//! `precast::layout`) and is also read by `build.rs`, which turns every
//! `pub const NAME: TYPE = VALUE;` line into a `#define NAME VALUE`
//! prepended to every shader. Keep one constant per line, with a plain
//! literal value, so both readers agree.

/// Bit of the attribute byte that holds the RMF: set = (SC)R, clear = R(SC).
pub const ATTR_RMF_BIT: u32 = 128;
/// Mask of the attribute byte that holds the RRL (up to 7 bits, n = 1..7).
pub const ATTR_RRL_MASK: u32 = 127;
/// Most RRL bits an attribute byte can hold (one bit is the RMF).
pub const MAX_RRL_BITS: u32 = 7;
/// Most iso surfaces a classification may combine (size of the GPU array).
pub const MAX_ISO: u32 = 4;
/// Most directional lights (size of the GPU array).
pub const MAX_LIGHTS: u32 = 4;
/// Cap on the subintervals of one voxel segment (Eq. 12 with RRL 127 would
/// ask for ~1e19); a segment never takes more than this many samples.
pub const MAX_SEGMENT_SUBINTERVALS: u32 = 4096;
/// Cap on the samples of one constant-step ray (guards against GPU hangs).
pub const MAX_RAY_SAMPLES: u32 = 1048576;
/// Below this optical depth x = sigma*h the compositing weight (1-e^-x)/sigma
/// is evaluated by its Taylor series (f32 has no expm1).
pub const SERIES_THRESHOLD: f32 = 0.1;
/// Slack subtracted inside Eq. 12's ceiling so that float noise on a segment
/// length of exactly 1 voxel does not double the subintervals (relative excess
/// of the error bound this allows: under 0.2 %).
pub const SUBINTERVAL_SLACK: f32 = 0.001;
/// Bound on |f - v| / range for Catmull-Rom reconstruction from voxels
/// spanning `range` (the negative lobes: (1.25^3 - 1) / 2 = 0.477, rounded up;
/// 1.25 is the largest sum of |weights| of the Catmull-Rom filter).
pub const FAR_VALUE_MARGIN: f32 = 0.5;
/// Bound on |gradient| / range per unit length (sqrt(3) * 1.5 * 1.25^2 =
/// 4.06, rounded up; 1.5 is the largest sum of |weights| of C1-2EF).
pub const FAR_GRADIENT_MARGIN: f32 = 4.1;
/// Bytes of one tile of the GPU volume buffer (one `uvec4`): 4 x 4 voxels of
/// a slice at 8 bits, 4 x 2 at 16 bits (see `Volume::to_gpu_tiles`).
pub const VOLUME_TILE_BYTES: u32 = 16;
/// Voxel columns (x) of one tile of the GPU volume buffer.
pub const VOLUME_TILE_X: u32 = 4;
/// Edge of the square pixel block one ray-casting workgroup covers (a
/// multiple of 4; see `invocation_pixel` in shaders/include/camera.glsl).
pub const RAYCAST_GROUP: u32 = 8;
/// Workgroup edge of the 3D attribute dispatch.
pub const ATTR_GROUP: u32 = 4;
/// Invocations per workgroup of the attribute pass's work-list dispatch
/// (shaders/attributes.comp, `ATTR_LIST=1`).
pub const ATTR_LIST_GROUP: u32 = 64;
/// Most workgroups per row of that indirect dispatch (`Params::list_row`):
/// 65535, the smallest `maxComputeWorkGroupCount[0]` (and `[1]`) Vulkan
/// allows; longer lists take several rows.
pub const ATTR_LIST_ROW: u32 = 65535;
/// Voxels along x that one invocation of the RMF support dispatch handles
/// (see shaders/rmf_support.comp).
pub const SUPPORT_RUN: u32 = 4;
/// Method ids in `Params::method`.
pub const METHOD_RSC: u32 = 0;
pub const METHOD_SCR: u32 = 1;
pub const METHOD_ADAPTIVE: u32 = 2;
/// `RAYCAST_METHOD` of the raycast.comp variant doing (SC)R from the
/// cell-gathered R8 tau/sigma (never in `Params::method`, which says (SC)R).
pub const METHOD_SCR_CELLS: u32 = 3;
