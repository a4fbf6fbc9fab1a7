//! Where a number comes from: the build (version and commit), the device
//! and its driver, and the date. The experiment and the benchmark stamp it
//! on what they write, so a result file says what made it.

use std::path::Path;
use std::process::Command;

/// The stamp.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Provenance {
    /// precast's version.
    pub precast: String,
    /// The git commit of the source tree the binary was built from
    /// (`-dirty` when it had uncommitted changes; `unknown` outside a
    /// checkout).
    pub commit: String,
    pub device: String,
    pub driver: String,
    /// UTC date, YYYY-MM-DD.
    pub date: String,
}

impl Provenance {
    pub fn new(device: &str, driver: &str) -> Provenance {
        Provenance {
            precast: env!("CARGO_PKG_VERSION").to_string(),
            commit: commit(Path::new(env!("CARGO_MANIFEST_DIR"))),
            device: device.to_string(),
            driver: driver.to_string(),
            date: today(),
        }
    }

    /// One line: `precast VERSION (COMMIT), DEVICE (DRIVER), DATE`, the date as YYYY-MM-DD.
    pub fn line(&self) -> String {
        format!(
            "precast {} ({}), {} ({}), {}",
            self.precast, self.commit, self.device, self.driver, self.date
        )
    }
}

/// The commit of the checkout at `dir`, by asking git.
fn commit(dir: &Path) -> String {
    let git = |args: &[&str]| {
        Command::new("git")
            .arg("-C")
            .arg(dir)
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match git(&["rev-parse", "--short=12", "HEAD"]) {
        Some(c) if !c.is_empty() => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty {
                format!("{c}-dirty")
            } else {
                c
            }
        }
        _ => String::from("unknown"),
    }
}

/// Today's UTC date.
fn today() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (y, m, d) = civil_from_days((secs / 86_400) as i64);
    format!("{y:04}-{m:02}-{d:02}")
}

/// The proleptic Gregorian date of `days` since 1970-01-01 (Hinnant's
/// `civil_from_days`, <https://howardhinnant.github.io/date_algorithms.html>).
fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(59), (1970, 3, 1));
        assert_eq!(civil_from_days(10_957), (2000, 1, 1));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
        assert_eq!(civil_from_days(20_805), (2026, 12, 18));
        assert_eq!(civil_from_days(-1), (1969, 12, 31));
        assert_eq!(today().len(), 10);
    }
}
