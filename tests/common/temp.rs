//! A test's scratch folder: fresh when made, removed when the test is done
//! with it, kept when the test fails (a panic) so that its files can be
//! read. Shared by `files.rs` and `cli.rs` (included by path).

use std::ffi::OsStr;
use std::ops::Deref;
use std::path::{Path, PathBuf};

/// A folder under the system's temporary folder, removed on drop unless
/// the thread is panicking.
#[derive(Debug)]
pub struct TempDir(PathBuf);

impl TempDir {
    /// Makes `std::env::temp_dir()/name` afresh (removing what a run
    /// before left there).
    pub fn new(name: &str) -> TempDir {
        let dir = std::env::temp_dir().join(name);
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
}

impl Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for TempDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<OsStr> for TempDir {
    fn as_ref(&self) -> &OsStr {
        self.0.as_os_str()
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}
