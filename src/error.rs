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
    #[error("scene {}: {msg}", path.display())]
    Scene { path: PathBuf, msg: String },
    /// The viewer's window or event loop (no display, window creation...).
    #[error("window: {0}")]
    Window(String),
    #[error("invalid render option: {0}")]
    Options(String),
    #[error("image {}: {msg}", path.display())]
    Image { path: PathBuf, msg: String },
    #[error("{}: {cause}", path.display())]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
}

pub type Result<T> = std::result::Result<T, Error>;
