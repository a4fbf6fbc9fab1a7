//! # precast
//!
//! Controlled-precision volume ray casting after Sano, Kobayashi & Nakamura,
//! *A Pre-attributed Resampling Algorithm for Controlled-Precision Volume
//! Ray-Casting* (IPSJ 2000), on Vulkan compute with an f64 CPU reference.
//!
//! Layout:
//! - model code shared by both backends: [`options`] (the render options),
//!   [`params`] (the GPU parameter block), [`filter`], [`transfer`],
//!   [`integral`], [`composite`], [`estimate`], [`attributes`],
//!   [`subdivision`], [`grid`], [`camera`], [`orientation`], [`clip`], [`brick`], [`volume`],
//!   [`formats`], [`scene`] (and [`tree`], scene tables given as trees), [`picture`];
//! - [`cpu`]: the reference renderer, one module per shader it mirrors;
//! - [`gpu`]: the Vulkan layer (`vulkan`), one module per pass (`passes`)
//!   and the renderer that runs them;
//! - [`render`]: the front door (`Renderer`).

pub mod attribute_maps;
pub mod attributes;
pub mod batch;
pub mod blend;
pub mod brick;
pub mod bytes;
pub mod camera;
pub mod clip;
pub mod composite;
pub mod cpu;
pub mod error;
pub mod estimate;
pub mod experiment;
pub mod extrema;
pub mod filter;
pub mod formats;
pub mod gpu;
pub mod grid;
pub mod integral;
pub mod options;
pub mod orientation;
pub mod params;
pub mod parts;
pub mod picture;
pub mod plot;
pub mod provenance;
pub mod render;
pub mod scene;
pub mod source;
pub mod stats;
pub mod subdivision;
#[cfg(test)]
mod test_rng;
pub mod transfer;
pub mod transfer_table;
pub mod tree;
pub mod viewer;
pub mod volume;

pub use params::layout;
