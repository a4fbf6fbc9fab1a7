//! Single definition of the constants that Rust and GLSL share.
//!
//! This file is the module `params::layout` (re-exported as
//! `precast::layout`) and is also read by `build.rs`, which turns every
//! `pub const NAME: TYPE = VALUE;` line into a `#define NAME VALUE`
//! prepended to every shader. Keep one constant per line, with a plain
//! literal value, so both readers agree.

/// Attribute byte of a region with RMF = (SC)R (see `attributes`, "The
/// attribute byte").
pub const ATTR_SCR: u32 = 0;
/// Attribute byte of an R(SC) region whose error measure D is 0.
pub const ATTR_D_ZERO: u32 = 1;
/// First attribute byte of the log-quantised D of an R(SC) region: byte
/// `ATTR_D_FIRST + 8 (e - ATTR_D_MIN_EXP) + m` stands for D = (1 + m/8) 2^e.
pub const ATTR_D_FIRST: u32 = 2;
/// Exponent e of the smallest coded D, 2^-12 (smaller D are coded as it).
pub const ATTR_D_MIN_EXP: i32 = -12;
/// The largest attribute byte: D at or above its value (1.625 * 2^19), a
/// saturated code that the per-pixel mode treats as unbounded.
pub const ATTR_D_SATURATED: u32 = 255;
/// Most RRL bits of the paper's mode (Eqs. 9-12; levels 0 .. 127).
pub const MAX_RRL_BITS: u32 = 7;
/// `Params::render.error_model`: which D(c) the attribute pass stores.
pub const ERROR_MODEL_PAPER: u32 = 0;
pub const ERROR_MODEL_PIXEL: u32 = 1;
/// Most iso surfaces a classification may combine (size of the GPU array).
pub const MAX_ISO: u32 = 4;
/// Most directional lights (size of the GPU array).
pub const MAX_LIGHTS: u32 = 4;
/// Most control points of each function of a transfer table (sizes of the
/// GPU arrays; `transfer::Table`): scalar opacity, gradient opacity, colour.
pub const MAX_TABLE_POINTS: u32 = 64;
/// The largest opacity per unit distance a transfer table takes (an
/// opacity of 1 would be an infinite extinction).
pub const TABLE_MAX_ALPHA: f32 = 0.999999;
/// `transfer::Table::channel`: which colour component tau carries; GRAY
/// ignores the colour (a table without colour points).
pub const CHANNEL_GRAY: u32 = 3;
/// Most clip planes (size of the GPU array; `clip`).
pub const MAX_CLIP_PLANES: u32 = 4;
/// `Params::brick.mode`: a whole render; a brick's samples only, its
/// accumulation fresh (a part of `render --brick`, or the first brick of a
/// bricked render); a brick's samples continuing the accumulation the
/// output images hold (the next bricks of a bricked render, in view order).
pub const BRICK_NONE: u32 = 0;
pub const BRICK_PART: u32 = 1;
pub const BRICK_CARRY: u32 = 2;
/// The first sweep of a bricked per-pixel render: each brick adds its
/// segments' allocation weight to the pixel's (no samples).
pub const BRICK_WEIGHT: u32 = 3;
/// Ghost layers of a brick's voxel box (`brick::Brick::voxel_box`): the
/// attribute pass of a region reads its 5^3 voxels (2 each side), the RMF
/// support check reads the 3^3 regions around it (1 more), so a brick's
/// regions see exactly the whole volume's data through 3 layers; the ray
/// casters read less (R(SC) 2 below and 2 above, (SC)R 1 and 1).
pub const GHOST: u32 = 3;
/// Cap on the subintervals of one voxel segment (Eq. 12 with RRL 127 would
/// ask for ~1e19); a segment never takes more than this many samples.
pub const MAX_SEGMENT_SUBINTERVALS: u32 = 4096;
/// Side, in voxel regions, of the blocks whose value bounds the value
/// projections' region walk reads before their regions' (`extrema`).
pub const PROJECT_BLOCK: u32 = 4;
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
/// Most workgroups per row of that indirect dispatch (`Params::dispatch.list_row`):
/// 65535, the smallest `maxComputeWorkGroupCount[0]` (and `[1]`) Vulkan
/// allows; longer lists take several rows.
pub const ATTR_LIST_ROW: u32 = 65535;
/// Voxels along x that one invocation of the RMF support dispatch handles
/// (see shaders/rmf_support.comp).
pub const SUPPORT_RUN: u32 = 4;
/// Method ids in `Params::options.method`.
pub const METHOD_RSC: u32 = 0;
pub const METHOD_SCR: u32 = 1;
pub const METHOD_ADAPTIVE: u32 = 2;
/// `RAYCAST_METHOD` of the raycast.comp variant doing (SC)R from the
/// cell-gathered R8 tau/sigma (never in `Params::options.method`, which says (SC)R).
pub const METHOD_SCR_CELLS: u32 = 3;
/// `RenderOptions::blend` (`blend::Blend`): front-to-back compositing, or a
/// projection of the reconstructed value along the ray (its largest,
/// smallest or mean value).
pub const BLEND_COMPOSITE: u32 = 0;
pub const BLEND_MIP: u32 = 1;
pub const BLEND_MINIP: u32 = 2;
pub const BLEND_AVERAGE: u32 = 3;
