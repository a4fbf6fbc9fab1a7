//! The one GPU parameter block, `Params`: the only uniform block of every
//! shader, grouped by concern (camera, volume, dispatch, render, transfer,
//! shading, clip, brick).
//!
//! Its members are listed once, in `block.rs`: the `params_block!` macro
//! below expands that list into `#[repr(C)]` bytemuck structs, and
//! `build.rs` expands the same file into the GLSL structs and block every
//! shader includes. Every group is whole 16-byte slots, so std140 lays it
//! out as `#[repr(C)]` does; `tests/shaders.rs` reads every member's offset
//! out of the compiled SPIR-V with naga and compares it with [`members`].
//! The render options themselves live in `options`; this module only
//! turns them (with the grid, camera and transfer function) into bytes.

use bytemuck::Zeroable as _;
use glam::DVec3;

use crate::brick::Brick;
use crate::camera::{Camera, Projection};
use crate::grid::Grid;
use crate::options::OptionParams;
use crate::transfer::Transfer;

pub mod layout;

pub use crate::blend::Blend;
pub use crate::options::{
    Method, RenderOptions, TexFormat, DEFAULT_ERT_RESIDUAL, MAX_IMAGE_EDGE, MIN_STEP,
};

/// One member of the block as the shaders see it: its group, name, GLSL
/// type, array length (0: not an array) and byte offset in [`Params`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Member {
    pub group: &'static str,
    pub group_type: &'static str,
    pub name: &'static str,
    pub glsl: &'static str,
    pub array: u32,
    pub offset: u32,
}

/// The Rust type of a GLSL member type.
macro_rules! rust_type {
    (float) => {
        f32
    };
    (uint) => {
        u32
    };
    (uvec2) => {
        [u32; 2]
    };
    (vec3) => {
        [f32; 3]
    };
    (uvec3) => {
        [u32; 3]
    };
    (vec4 [$n:tt]) => {
        [[f32; 4]; array_len!($n)]
    };
    (uvec4 [$n:tt]) => {
        [[u32; 4]; array_len!($n)]
    };
}

/// An array length: a literal, or a `layout` constant.
macro_rules! array_len {
    ($n:literal) => {
        $n
    };
    ($n:ident) => {
        layout::$n as usize
    };
}

/// The length of a member's array (0: none).
macro_rules! member_array {
    () => {
        0
    };
    ($n:tt) => {
        array_len!($n) as u32
    };
}

/// Expands `block.rs` into the group structs, `Params` and [`members`].
macro_rules! params_block {
    ($(
        $(#[doc = $gdoc:literal])*
        $group:ident : $Group:ident {
            $(
                $(#[doc = $doc:literal])*
                $field:ident : $glsl:ident $([$len:tt])?
            ),* $(,)?
        }
    )*) => {
        $(
            $(#[doc = $gdoc])*
            #[repr(C)]
            #[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
            pub struct $Group {
                $(
                    $(#[doc = $doc])*
                    pub $field: rust_type!($glsl $([$len])?),
                )*
            }
        )*

        /// The uniform block shared by every shader (std140; see the
        /// module doc): one member per group.
        #[repr(C)]
        #[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
        pub struct Params {
            /// The render options the shaders read (`options/fields.rs`).
            pub options: OptionParams,
            $(
                $(#[doc = $gdoc])*
                pub $group: $Group,
            )*
        }

        /// Every member of [`Params`] in declaration order, less the
        /// `options` group's padding.
        pub fn members() -> Vec<Member> {
            let mut out: Vec<Member> = OptionParams::members()
                .into_iter()
                .map(|(name, glsl, offset)| Member {
                    group: "options",
                    group_type: "OptionParams",
                    name,
                    glsl,
                    array: 0,
                    offset: std::mem::offset_of!(Params, options) as u32 + offset,
                })
                .collect();
            $($(
                out.push(Member {
                    group: stringify!($group),
                    group_type: stringify!($Group),
                    name: stringify!($field),
                    glsl: stringify!($glsl),
                    array: member_array!($($len)?),
                    offset: (std::mem::offset_of!(Params, $group)
                        + std::mem::offset_of!($Group, $field)) as u32,
                });
            )*)*
            out
        }
    };
}

include!("block.rs");

impl Default for Params {
    /// All zero (the arrays are longer than `Default` derives for).
    fn default() -> Self {
        bytemuck::Zeroable::zeroed()
    }
}

/// 256 bytes as 16 std140 `uvec4`s, byte 4 k + j in byte j of word k.
fn pack_table(t: &[u8; 256]) -> [[u32; 4]; 16] {
    let mut out = [[0u32; 4]; 16];
    for (i, &b) in t.iter().enumerate() {
        out[i / 16][(i / 4) % 4] |= u32::from(b) << (8 * (i % 4));
    }
    out
}

fn v3(v: DVec3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn v4(v: DVec3, w: f64) -> [f32; 4] {
    [v.x as f32, v.y as f32, v.z as f32, w as f32]
}

impl Params {
    /// Builds the block; `bits` is the volume's stored precision.
    pub fn new(
        grid: &Grid,
        bits: u8,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
    ) -> Params {
        let unit = grid.unit();
        let b = camera.basis();
        let (kind, wscale) = match camera.projection {
            Projection::Orthographic { height } => (0, 0.5 * height / unit),
            Projection::Perspective { fov_y } => (1, (0.5 * fov_y.to_radians()).tan()),
        };
        let mut p = Params::default();
        p.camera = CameraParams {
            eye: v3(camera.eye / unit),
            perspective: kind,
            forward: v3(b.forward),
            view_scale: wscale as f32,
            right: v3(b.right),
            up: v3(b.up),
            ..CameraParams::zeroed()
        };
        p.volume = VolumeParams {
            dims: grid.dims,
            bits: bits as u32,
            ratio: v3(grid.ratio()),
            centre: v3(grid.centre()),
            vox_hi: grid.dims.map(|n| n.saturating_sub(1)),
            ..VolumeParams::zeroed()
        };
        p.options = opts.gpu();
        let derived = opts.derived(tf);
        p.render = RenderParams {
            error_model: opts.error_model(),
            pixel_ert_cap: derived.pixel_ert_cap as f32,
            ert_transmittance: derived.ert_transmittance.min(3.0e38) as f32,
            scr_quantum: derived.scr_quantum as f32,
            estimate: u32::from(derived.estimate),
            rrl_table: pack_table(&crate::subdivision::rrl_table(opts.eb, opts.bits)),
            ..RenderParams::zeroed()
        };
        let t = &mut p.transfer;
        t.tau_scale = tf.tau_max() as f32;
        t.sigma_scale = tf.sigma_max() as f32;
        t.shade_max = tf.shade_max() as f32;
        t.iso_count = tf.surfaces.len() as u32;
        for (dst, s) in t.iso.iter_mut().zip(&tf.surfaces) {
            *dst = [s.value as f32, s.opacity as f32, s.thickness as f32, 0.0];
        }
        if let Some(table) = &tf.table {
            for (i, q) in table.opacity.iter().enumerate() {
                t.table_og[i][0] = q[0] as f32;
                t.table_og[i][1] = q[1] as f32;
            }
            for (i, q) in table.gradient.iter().enumerate() {
                t.table_og[i][2] = q[0] as f32;
                t.table_og[i][3] = q[1] as f32;
            }
            for (i, q) in table.colour.iter().enumerate() {
                t.table_colour[i] = q.map(|v| v as f32);
            }
            t.table_density = table.density as f32;
            t.table_shade = u32::from(table.shade);
        }
        let sh = &tf.shading;
        let s = &mut p.shading;
        s.ambient = sh.ambient as f32;
        s.diffuse = sh.diffuse as f32;
        s.specular = sh.specular as f32;
        s.shininess = sh.shininess as f32;
        s.view = v3(sh.view);
        s.light_count = sh.lights.len() as u32;
        for ((dst, h), l) in s.lights.iter_mut().zip(&mut s.halfway).zip(&sh.lights) {
            *dst = v4(l.direction, l.intensity);
            *h = v4(crate::transfer::half_vector(l, sh), 0.0);
        }
        let bounds = opts.clip.bounds(grid);
        p.clip.lo = v3(bounds.lo);
        p.clip.hi = v3(bounds.hi);
        p.clip.plane_count = bounds.planes.len() as u32;
        for (dst, (n, c)) in p.clip.planes.iter_mut().zip(&bounds.planes) {
            *dst = v4(*n, *c);
        }
        if let Some(b) = &opts.brick {
            p.set_brick(b, layout::BRICK_PART);
        }
        p
    }

    /// Restricts the casters to brick `b`'s samples, in `mode`
    /// (`layout::BRICK_PART` or `BRICK_CARRY`).
    pub fn set_brick(&mut self, b: &Brick, mode: u32) {
        let (lo, hi) = b.faces();
        // The shaders' infinity is INF = 3e38 (grid.glsl).
        let f = |v: f64| v.clamp(-3.0e38, 3.0e38) as f32;
        self.brick.mode = mode;
        self.brick.lo = b.lo;
        self.brick.hi = b.hi;
        self.brick.face_lo = lo.map(f);
        self.brick.face_hi = hi.map(f);
    }

    /// Makes the voxel textures hold voxels `lo .. hi` (exclusive) of the
    /// volume (`brick::Brick::voxel_box`).
    pub fn set_voxel_box(&mut self, lo: [u32; 3], hi: [u32; 3]) {
        self.volume.vox_lo = lo;
        self.volume.vox_hi = [0, 1, 2].map(|a| hi[a] - 1);
    }
}
