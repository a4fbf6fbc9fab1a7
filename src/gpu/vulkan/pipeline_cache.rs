//! A persistent `VkPipelineCache`: desktop drivers keep compiled pipelines
//! in it, so a later process skips their compilation.
//!
//! The file is precast's own envelope around the driver's blob, and nothing
//! in it is trusted: it is used only if its magic, its key (vendor, device,
//! driver version, pipeline-cache UUID and the hash of every shipped SPIR-V
//! variant), its length, its checksum and the Vulkan header inside the blob
//! (`VkPipelineCacheHeaderVersionOne`) all match this device and these
//! shaders. Anything else (a truncated, corrupt or foreign file, a driver
//! update, a rebuilt shader) is ignored: the cache starts empty and the file
//! is rewritten when the context drops. Writes go to a temporary file that
//! is renamed into place, so a reader never sees half a file.
//!
//! One file per device and driver (`pipelines-VENDOR-DEVICE-DRIVER-UUID.bin`)
//! under [`default_dir`]; the shader hash lives inside, so a rebuilt precast
//! replaces its file instead of adding one.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use ash::vk;

use crate::gpu::vulkan::error::{GpuResult, VkResultExt};

/// First bytes of a precast pipeline-cache file (format version 1).
const MAGIC: &[u8; 8] = b"precpc\x00\x01";
/// Bytes of the envelope before the driver's blob (see `envelope`).
const ENVELOPE_BYTES: usize = 8 + 4 * 3 + vk::UUID_SIZE + 8 * 3;
/// Largest file read back (a desktop driver's cache of precast's few dozen
/// pipelines is a few MiB); a larger file is ignored unread.
const MAX_FILE_BYTES: u64 = 256 << 20;

/// Where the persistent cache lives.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum CacheSetting {
    /// No file: pipelines are built from scratch in every process.
    #[default]
    Off,
    /// Read and write the cache file in this folder (created if missing).
    Dir(PathBuf),
}

impl CacheSetting {
    /// `PRECAST_PIPELINE_CACHE`: `off` (or `0`, `no`, `false`) turns the cache
    /// off, any other value names the folder; unset: [`default_dir`] (off if
    /// there is no home folder).
    pub fn from_env() -> CacheSetting {
        match std::env::var_os("PRECAST_PIPELINE_CACHE") {
            Some(v) => {
                let text = v.to_string_lossy().trim().to_ascii_lowercase();
                if matches!(text.as_str(), "" | "off" | "0" | "no" | "false") {
                    CacheSetting::Off
                } else {
                    CacheSetting::Dir(PathBuf::from(v))
                }
            }
            None => default_dir().map_or(CacheSetting::Off, CacheSetting::Dir),
        }
    }
}

/// `$XDG_CACHE_HOME/precast`, else `$HOME/.cache/precast`.
pub fn default_dir() -> Option<PathBuf> {
    let xdg = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .filter(|p| p.is_absolute());
    xdg.or_else(|| {
        std::env::var_os("HOME")
            .map(PathBuf::from)
            .filter(|p| p.is_absolute())
            .map(|h| h.join(".cache"))
    })
    .map(|d| d.join("precast"))
}

/// What became of the cache file when the context was made.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CacheStatus {
    /// The persistent cache is off.
    Off,
    /// No file yet: the cache starts empty and is written at the end.
    New,
    /// The file matched and its blob (this many bytes) seeded the cache.
    Loaded(usize),
    /// The file was not used (the reason); it is rewritten at the end.
    Ignored(String),
}

impl std::fmt::Display for CacheStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CacheStatus::Off => write!(f, "off"),
            CacheStatus::New => write!(f, "new"),
            CacheStatus::Loaded(n) => write!(f, "loaded ({n} bytes)"),
            CacheStatus::Ignored(why) => write!(f, "ignored ({why})"),
        }
    }
}

/// What the file must match: the device, its driver and precast's shaders.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CacheKey {
    pub vendor_id: u32,
    pub device_id: u32,
    pub driver_version: u32,
    pub uuid: [u8; vk::UUID_SIZE],
    pub shader_hash: u64,
}

impl CacheKey {
    pub fn of(props: &vk::PhysicalDeviceProperties) -> CacheKey {
        CacheKey {
            vendor_id: props.vendor_id,
            device_id: props.device_id,
            driver_version: props.driver_version,
            uuid: props.pipeline_cache_uuid,
            shader_hash: shader_hash(),
        }
    }

    /// The cache file's name for this device and driver.
    pub fn file_name(&self) -> String {
        let uuid: String = self.uuid.iter().map(|b| format!("{b:02x}")).collect();
        format!(
            "pipelines-{:04x}-{:04x}-{:08x}-{uuid}.bin",
            self.vendor_id, self.device_id, self.driver_version
        )
    }
}

/// FNV-1a, 64 bits: a checksum against corruption (not an authenticator:
/// the blob is also checked by the driver, which must reject bad data).
pub fn fnv1a(bytes: &[u8], seed: u64) -> u64 {
    bytes.iter().fold(seed, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}
const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// Hash of every shader variant precast ships (names, defines and SPIR-V).
pub fn shader_hash() -> u64 {
    static HASH: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    *HASH.get_or_init(|| {
        crate::gpu::spirv::VARIANTS
            .iter()
            .fold(FNV_OFFSET, |h, (stem, key, code)| {
                let h = fnv1a(stem.as_bytes(), h);
                let h = fnv1a(key.as_bytes(), fnv1a(&[0], h));
                fnv1a(code, fnv1a(&[0], h))
            })
    })
}

/// The envelope: magic, key, blob length and checksum, little-endian.
fn envelope(key: &CacheKey, blob: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(ENVELOPE_BYTES + blob.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&key.vendor_id.to_le_bytes());
    out.extend_from_slice(&key.device_id.to_le_bytes());
    out.extend_from_slice(&key.driver_version.to_le_bytes());
    out.extend_from_slice(&key.uuid);
    out.extend_from_slice(&key.shader_hash.to_le_bytes());
    out.extend_from_slice(&(blob.len() as u64).to_le_bytes());
    out.extend_from_slice(&fnv1a(blob, FNV_OFFSET).to_le_bytes());
    out.extend_from_slice(blob);
    out
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    let mut w = [0u8; 8];
    w.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(w)
}

/// The driver blob of a cache file's bytes, or why they cannot be used.
pub fn open_envelope<'a>(file: &'a [u8], key: &CacheKey) -> Result<&'a [u8], String> {
    if file.len() < ENVELOPE_BYTES {
        return Err(format!("{} bytes, shorter than its header", file.len()));
    }
    if &file[..8] != MAGIC {
        return Err(String::from("not a precast pipeline cache"));
    }
    let mut uuid = [0u8; vk::UUID_SIZE];
    uuid.copy_from_slice(&file[20..20 + vk::UUID_SIZE]);
    let at = 20 + vk::UUID_SIZE;
    let found = CacheKey {
        vendor_id: u32_at(file, 8),
        device_id: u32_at(file, 12),
        driver_version: u32_at(file, 16),
        uuid,
        shader_hash: u64_at(file, at),
    };
    if (found.vendor_id, found.device_id, found.uuid) != (key.vendor_id, key.device_id, key.uuid) {
        return Err(String::from("made for another device"));
    }
    if found.driver_version != key.driver_version {
        return Err(String::from("made by another driver version"));
    }
    if found.shader_hash != key.shader_hash {
        return Err(String::from("made for other shaders"));
    }
    let len = u64_at(file, at + 8);
    let blob = &file[ENVELOPE_BYTES..];
    if len != blob.len() as u64 {
        return Err(format!(
            "truncated or padded: {} blob bytes, header says {len}",
            blob.len()
        ));
    }
    if fnv1a(blob, FNV_OFFSET) != u64_at(file, at + 16) {
        return Err(String::from("checksum mismatch"));
    }
    check_vulkan_header(blob, key)?;
    Ok(blob)
}

/// The blob's own `VkPipelineCacheHeaderVersionOne` must name this device.
fn check_vulkan_header(blob: &[u8], key: &CacheKey) -> Result<(), String> {
    const HEADER: usize = 16 + vk::UUID_SIZE;
    if blob.len() < HEADER {
        return Err(String::from("driver blob shorter than its Vulkan header"));
    }
    let header_len = u32_at(blob, 0) as usize;
    let version = u32_at(blob, 4);
    if header_len < HEADER || header_len > blob.len() {
        return Err(format!("driver blob header length {header_len} is invalid"));
    }
    if version != vk::PipelineCacheHeaderVersion::ONE.as_raw() as u32 {
        return Err(format!("driver blob header version {version} is unknown"));
    }
    if u32_at(blob, 8) != key.vendor_id
        || u32_at(blob, 12) != key.device_id
        || blob[16..HEADER] != key.uuid
    {
        return Err(String::from("driver blob is for another device"));
    }
    Ok(())
}

/// The context's pipeline cache, with the file it came from and goes to.
pub struct PipelineCache {
    pub(crate) raw: vk::PipelineCache,
    file: Option<PathBuf>,
    key: CacheKey,
    status: CacheStatus,
    /// Set when a pipeline was created through the cache since it was loaded.
    dirty: AtomicBool,
}

impl PipelineCache {
    /// Creates the cache, seeded from the file for `key` in `setting`'s
    /// folder when that file is sound. Never fails because of the file.
    pub(crate) fn new(
        device: &ash::Device,
        setting: &CacheSetting,
        key: CacheKey,
    ) -> GpuResult<PipelineCache> {
        let file = match setting {
            CacheSetting::Off => None,
            CacheSetting::Dir(d) => Some(d.join(key.file_name())),
        };
        let bytes = file.as_deref().map(read_capped);
        let (status, seed): (CacheStatus, &[u8]) = match &bytes {
            None => (CacheStatus::Off, &[]),
            Some(Ok(None)) => (CacheStatus::New, &[]),
            Some(Err(why)) => (CacheStatus::Ignored(why.clone()), &[]),
            Some(Ok(Some(b))) => match open_envelope(b, &key) {
                Ok(blob) => (CacheStatus::Loaded(blob.len()), blob),
                Err(why) => (CacheStatus::Ignored(why), &[]),
            },
        };
        let info = vk::PipelineCacheCreateInfo::default().initial_data(seed);
        // SAFETY: valid device; the seed (if any) passed every check above,
        // including its Vulkan header against this device, and outlives the call.
        let created = unsafe { device.create_pipeline_cache(&info, None) };
        let (raw, status) = match created {
            Ok(raw) => (raw, status),
            // A driver that still refuses the data gets an empty cache.
            Err(e) if !seed.is_empty() => {
                let empty = vk::PipelineCacheCreateInfo::default();
                // SAFETY: as above, with no initial data.
                let raw = unsafe { device.create_pipeline_cache(&empty, None) }
                    .vk("vkCreatePipelineCache")?;
                (
                    raw,
                    CacheStatus::Ignored(format!("the driver refused it ({e})")),
                )
            }
            Err(e) => {
                return Err(crate::gpu::vulkan::error::vk_error(
                    "vkCreatePipelineCache",
                    e,
                ))
            }
        };
        Ok(PipelineCache {
            raw,
            file,
            key,
            status,
            dirty: AtomicBool::new(false),
        })
    }

    pub fn status(&self) -> &CacheStatus {
        &self.status
    }

    /// The file this cache is read from and written to (`None`: off).
    pub fn file(&self) -> Option<&Path> {
        self.file.as_deref()
    }

    /// Notes that a pipeline was created through the cache.
    pub(crate) fn touch(&self) {
        self.dirty.store(true, Ordering::Relaxed);
    }

    /// Writes the cache to its file if pipelines were created since it was
    /// loaded, or if the file was missing or ignored. Errors are returned,
    /// never fatal: the cache only saves time.
    pub(crate) fn save(&self, device: &ash::Device) -> Result<(), String> {
        let Some(file) = &self.file else {
            return Ok(());
        };
        let stale = !matches!(self.status, CacheStatus::Loaded(_));
        if !self.dirty.swap(false, Ordering::Relaxed) && !stale {
            return Ok(());
        }
        // SAFETY: the cache is a live object of this device; no pipeline is
        // being created (callers save when no other thread uses the context).
        let blob = unsafe { device.get_pipeline_cache_data(self.raw) }
            .map_err(|e| format!("vkGetPipelineCacheData failed: {e}"))?;
        write_atomically(file, &envelope(&self.key, &blob))
    }

    /// Destroys the cache (after saving it with [`save`](Self::save)).
    pub(crate) fn destroy(&mut self, device: &ash::Device) {
        // SAFETY: no pipeline creation uses the cache any more (the context
        // is being dropped); null after the first call, which Vulkan ignores.
        unsafe { device.destroy_pipeline_cache(self.raw, None) };
        self.raw = vk::PipelineCache::null();
    }
}

/// The file's bytes (`None` if it does not exist), refusing absurd sizes.
fn read_capped(path: &Path) -> Result<Option<Vec<u8>>, String> {
    let meta = match std::fs::metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("cannot read it: {e}")),
    };
    if !meta.is_file() {
        return Err(String::from("not a regular file"));
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(format!(
            "{} bytes, larger than any cache precast writes",
            meta.len()
        ));
    }
    std::fs::read(path)
        .map(Some)
        .map_err(|e| format!("cannot read it: {e}"))
}

/// Writes `bytes` to a temporary file beside `path` and renames it there.
fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), String> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let tmp = path.with_extension(format!("tmp-{}", std::process::id()));
    std::fs::write(&tmp, bytes).map_err(|e| format!("cannot write {}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        format!("cannot replace {}: {e}", path.display())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key() -> CacheKey {
        CacheKey {
            vendor_id: 0x10005,
            device_id: 7,
            driver_version: 0x1234,
            uuid: [3; vk::UUID_SIZE],
            shader_hash: 99,
        }
    }

    /// A blob with a valid Vulkan header for `key()` and some payload.
    fn blob() -> Vec<u8> {
        let k = key();
        let mut b = Vec::new();
        b.extend_from_slice(&32u32.to_le_bytes());
        b.extend_from_slice(&1u32.to_le_bytes());
        b.extend_from_slice(&k.vendor_id.to_le_bytes());
        b.extend_from_slice(&k.device_id.to_le_bytes());
        b.extend_from_slice(&k.uuid);
        b.extend_from_slice(b"driver payload");
        b
    }

    #[test]
    fn envelope_round_trips() {
        let file = envelope(&key(), &blob());
        assert_eq!(file.len(), ENVELOPE_BYTES + blob().len());
        assert_eq!(open_envelope(&file, &key()), Ok(&blob()[..]));
    }

    #[test]
    fn every_damage_is_refused() {
        let good = envelope(&key(), &blob());
        let refused = |bytes: &[u8], k: &CacheKey, needle: &str| {
            let why = open_envelope(bytes, k).expect_err("must be refused");
            assert!(why.contains(needle), "{why:?} should say {needle:?}");
        };
        refused(&good[..10], &key(), "shorter than its header");
        refused(&good[..good.len() - 1], &key(), "truncated");
        let mut longer = good.clone();
        longer.push(0);
        refused(&longer, &key(), "truncated or padded");
        let mut magic = good.clone();
        magic[0] ^= 1;
        refused(&magic, &key(), "not a precast");
        let mut flipped = good.clone();
        *flipped.last_mut().unwrap() ^= 0x40;
        refused(&flipped, &key(), "checksum");
        let other_device = CacheKey {
            device_id: 8,
            ..key()
        };
        refused(&good, &other_device, "another device");
        let other_driver = CacheKey {
            driver_version: 1,
            ..key()
        };
        refused(&good, &other_driver, "another driver version");
        let other_shaders = CacheKey {
            shader_hash: 1,
            ..key()
        };
        refused(&good, &other_shaders, "other shaders");
        // A consistent envelope around a blob for another device, or with a
        // broken Vulkan header, is refused by the inner check.
        let mut foreign = blob();
        foreign[12] ^= 1;
        refused(&envelope(&key(), &foreign), &key(), "another device");
        let mut bad_len = blob();
        bad_len[0] = 200;
        refused(&envelope(&key(), &bad_len), &key(), "header length");
        let mut bad_version = blob();
        bad_version[4] = 2;
        refused(&envelope(&key(), &bad_version), &key(), "version");
        refused(
            &envelope(&key(), &blob()[..20]),
            &key(),
            "shorter than its Vulkan header",
        );
    }

    #[test]
    fn names_and_hashes() {
        assert_eq!(
            key().file_name(),
            format!("pipelines-10005-0007-00001234-{}.bin", "03".repeat(16))
        );
        // FNV-1a test vectors (Fowler, Noll, Vo: "a" and "foobar", 64 bits).
        assert_eq!(fnv1a(b"a", FNV_OFFSET), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a(b"foobar", FNV_OFFSET), 0x8594_4171_f739_67e8);
        assert_eq!(shader_hash(), shader_hash());
        assert_ne!(shader_hash(), FNV_OFFSET);
    }

    #[test]
    fn settings_from_strings() {
        assert_eq!(CacheSetting::default(), CacheSetting::Off);
        assert!(default_dir().is_none_or(|d| d.ends_with("precast")));
    }
}
