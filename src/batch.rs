//! Deterministic batches of renders for job arrays: the jobs of a scene
//! list (one scene path per line) or of an orbit of one scene, numbered in
//! a fixed order with fixed output names, and split into `N` shards by job
//! number (job `j` is shard `j mod N`'s). Every machine of a CI matrix or a
//! Slurm array computes the same plan, renders only its shard, and the
//! union of the shards' outputs is the single-machine batch, file for file
//! and byte for byte (a render depends only on its scene, options and
//! device). No scheduler: the array is the scheduler.

use std::path::{Path, PathBuf};

use glam::DMat3;

use crate::camera::Camera;
use crate::error::{Error, Result};

/// Shard `index` of `count` (0-based, as Slurm's `SLURM_ARRAY_TASK_ID`
/// with `--array=0-(N-1)` and a CI matrix index are).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: u32,
    pub count: u32,
}

impl Shard {
    /// The whole batch.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `i/N` with `0 <= i < N`.
    pub fn parse(s: &str) -> std::result::Result<Shard, String> {
        let bad = || format!("a shard is i/N with 0 <= i < N (0-based), got '{s}'");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: u32 = i.trim().parse().map_err(|_| bad())?;
        let count: u32 = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    pub fn owns(&self, job: usize) -> bool {
        job as u64 % u64::from(self.count) == u64::from(self.index)
    }
}

/// One render of a batch.
#[derive(Clone, Debug, PartialEq)]
pub struct Job {
    /// Its number in the whole batch.
    pub number: usize,
    pub scene: PathBuf,
    /// The camera, where the job overrides the scene's (an orbit frame).
    pub camera: Option<Camera>,
    /// The output file name (no folder).
    pub output: String,
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .map_or_else(|| "scene".into(), |s| s.to_string_lossy().into_owned())
}

/// The jobs of a scene list: one scene path per line (relative to the
/// list's folder), `#` comments and blank lines ignored. Job `j` writes
/// `NNNN-STEM.png` (`j` with four digits, the scene file's stem), so a
/// scene listed twice gives two files. Every listed scene must exist.
pub fn list_jobs(list: &Path) -> Result<Vec<Job>> {
    let text = std::fs::read_to_string(list).map_err(|e| Error::Io {
        path: list.to_path_buf(),
        cause: e,
    })?;
    let base = list.parent().unwrap_or(Path::new("."));
    let bad = |msg: String| Error::Scene {
        path: list.to_path_buf(),
        msg,
    };
    let mut jobs = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let scene = base.join(line);
        if !scene.is_file() {
            return Err(bad(format!(
                "line {}: scene {} does not exist",
                n + 1,
                scene.display()
            )));
        }
        let number = jobs.len();
        jobs.push(Job {
            number,
            output: format!("{number:04}-{}.png", stem(&scene)),
            scene,
            camera: None,
        });
    }
    if jobs.is_empty() {
        return Err(bad("the list names no scene".into()));
    }
    Ok(jobs)
}

/// The jobs of an orbit: `frames` views of `scene` with the eye turned
/// about the camera's up axis through the target, `degrees` in all (frame
/// `k` at `k * degrees / frames`), written as `STEM-NNNN.png`.
pub fn orbit_jobs(scene: &Path, camera: &Camera, frames: u32, degrees: f64) -> Result<Vec<Job>> {
    let bad = |msg: String| Error::Scene {
        path: scene.to_path_buf(),
        msg,
    };
    if frames == 0 {
        return Err(bad("an orbit needs at least 1 frame".into()));
    }
    if !degrees.is_finite() {
        return Err(bad(format!(
            "the orbit angle must be finite, got {degrees}"
        )));
    }
    let up = camera.up.normalize();
    Ok((0..frames as usize)
        .map(|k| {
            let angle = (k as f64 * degrees / f64::from(frames)).to_radians();
            let offset = DMat3::from_axis_angle(up, angle) * (camera.eye - camera.target);
            Job {
                number: k,
                scene: scene.to_path_buf(),
                camera: Some(Camera {
                    eye: camera.target + offset,
                    ..*camera
                }),
                output: format!("{}-{k:04}.png", stem(scene)),
            }
        })
        .collect())
}

/// The jobs of `shard`, in batch order.
pub fn select(jobs: Vec<Job>, shard: Shard) -> Vec<Job> {
    jobs.into_iter().filter(|j| shard.owns(j.number)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_batch() {
        for n in 1..6u32 {
            let mut seen = vec![0; 23];
            for i in 0..n {
                let s = Shard::parse(&format!("{i}/{n}")).unwrap();
                for (j, c) in seen.iter_mut().enumerate() {
                    if s.owns(j) {
                        *c += 1;
                    }
                }
            }
            assert!(seen.iter().all(|&c| c == 1), "{n}: {seen:?}");
        }
        for bad in ["", "1", "2/2", "3/2", "0/0", "-1/2", "a/b", "1/2/3"] {
            assert!(Shard::parse(bad).is_err(), "{bad:?}");
        }
        assert_eq!(
            Shard::parse(" 1 / 3 ").unwrap(),
            Shard { index: 1, count: 3 }
        );
    }

    #[test]
    fn orbit_frames_turn_about_up_through_the_target() {
        use crate::camera::Projection;
        use glam::DVec3;
        let c = Camera {
            eye: DVec3::new(0.0, -10.0, 3.0),
            target: DVec3::new(1.0, 0.0, 0.0),
            up: DVec3::Z,
            projection: Projection::Orthographic { height: 5.0 },
            mirrored: false,
        };
        let jobs = orbit_jobs(Path::new("a/b.toml"), &c, 4, 360.0).unwrap();
        assert_eq!(jobs.len(), 4);
        assert_eq!(jobs[0].camera, Some(c));
        assert_eq!(jobs[3].output, "b-0003.png");
        // A quarter turn about +z through the target: the offset (-1, -10)
        // from the target becomes (10, -1); the height along up stays.
        let e = jobs[1].camera.unwrap().eye - c.target;
        assert!((e - DVec3::new(10.0, -1.0, 3.0)).length() < 1e-12, "{e:?}");
        assert!(orbit_jobs(Path::new("a.toml"), &c, 0, 360.0).is_err());
        assert!(orbit_jobs(Path::new("a.toml"), &c, 3, f64::NAN).is_err());
    }
}
