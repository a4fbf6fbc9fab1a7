//! The library's error type. Every variant names what went wrong and where
//! (file, option, Vulkan call); the CLI adds context with `anyhow`.

use std::path::PathBuf;

pub use crate::gpu::GpuError;
pub use crate::volume::VolumeError;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Volume(#[from] VolumeError),
    #[error(transparent)]
    Gpu(#[from] GpuError),
    #[error("scene {path}: {msg}")]
    Scene { path: PathBuf, msg: String },
    #[error("invalid render option: {0}")]
    Options(String),
    #[error("image {path}: {msg}")]
    Image { path: PathBuf, msg: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

pub type Result<T> = std::result::Result<T, Error>;
