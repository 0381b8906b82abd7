//! Where a study's rows come from: the study, the commit the binary was built from, the
//! geometry it planned in and the options that change its rows, kept as `study.json` in each
//! output folder. A resumed study refuses a folder written by another revision or with other
//! options, and `study merge` refuses to mix shards that disagree, so a table is never made of
//! rows planned by two different planners.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// The file name in an output folder.
pub const FILE: &str = "study.json";

/// The commit this binary was built from (`+dirty`: with uncommitted changes; `unknown`: not
/// built from a git checkout).
pub const REVISION: &str = env!("PALLETWIN_REVISION");

/// A fingerprint of the geometry the planners and the twin use: the six robots' URDFs (links,
/// joints, collision shapes), FNV-1a 64 in hex.
pub fn geometry() -> String {
    format!("{:016x}", urdf_hash())
}

/// FNV-1a 64 of `bytes`, continued from `h`.
fn fnv1a(mut h: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// [`geometry`]'s hash: the six URDFs in turn.
fn urdf_hash() -> u64 {
    world::RobotModelId::ALL
        .into_iter()
        .fold(0xcbf2_9ce4_8422_2325, |h, id| {
            fnv1a(h, robots::urdf_source(id).as_bytes())
        })
}

/// [`geometry`] for links shaped as `links` says: with convex hulls, the hull files
/// (robots/hulls) are folded in after the URDFs.
pub fn geometry_of(links: robots::LinkGeometry) -> String {
    match links {
        robots::LinkGeometry::Capsules => geometry(),
        robots::LinkGeometry::Hulls => {
            let h = world::RobotModelId::ALL
                .into_iter()
                .fold(urdf_hash(), |h, id| {
                    fnv1a(h, robots::hull_source(id).as_bytes())
                });
            format!("{h:016x}")
        }
    }
}

/// One output folder's provenance.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Provenance {
    /// The study (`depal`, ...).
    pub study: String,
    /// [`REVISION`] of the binary that wrote the rows.
    pub revision: String,
    /// [`geometry`] of that binary.
    pub geometry: String,
    /// The options that change the rows, by flag name.
    pub options: BTreeMap<String, String>,
    /// The shard (`I/N`) of the selection the folder holds; None: all of it.
    pub shard: Option<String>,
}

impl Provenance {
    /// This binary's provenance for `study` with `options`.
    pub fn new(study: &str, options: BTreeMap<String, String>, shard: Option<String>) -> Self {
        Provenance {
            study: study.to_string(),
            revision: REVISION.to_string(),
            geometry: geometry(),
            options,
            shard,
        }
    }

    /// The provenance written in folder `dir`; None when it has none (a folder written before
    /// provenance was recorded).
    pub fn read(dir: &Path) -> Result<Option<Provenance>, String> {
        let path = dir.join(FILE);
        if !path.exists() {
            return Ok(None);
        }
        let text =
            std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| format!("{}: not a study provenance file: {e}", path.display()))
    }

    /// Write it to folder `dir`.
    pub fn write(&self, dir: &Path) -> Result<PathBuf, String> {
        let path = dir.join(FILE);
        let text = serde_json::to_string_pretty(self).map_err(|e| e.to_string())?;
        std::fs::write(&path, text + "\n").map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(path)
    }

    /// What differs from `other` in what makes the rows (the study, revision, geometry and
    /// options; not the shard), as `field: a against b`; None when the rows are alike. Two
    /// `+dirty` builds of one commit compare equal: their uncommitted changes are not known.
    pub fn difference(&self, other: &Provenance) -> Option<String> {
        if self.study != other.study {
            return Some(format!("study `{}` against `{}`", self.study, other.study));
        }
        if self.revision != other.revision {
            return Some(format!(
                "revision {} against {}",
                self.revision, other.revision
            ));
        }
        if self.geometry != other.geometry {
            return Some(format!(
                "geometry {} against {}",
                self.geometry, other.geometry
            ));
        }
        if self.options != other.options {
            return Some(format!(
                "options {:?} against {:?}",
                self.options, other.options
            ));
        }
        None
    }
}

/// The provenance every file of `files` agrees on (each read from the file's folder): Err
/// names the first two that differ, or a file whose folder records none among files that do.
/// Ok(None) when no folder records one (folders written before provenance was recorded).
pub fn common(files: &[PathBuf]) -> Result<Option<Provenance>, String> {
    let mut first: Option<(Provenance, &PathBuf)> = None;
    let mut unrecorded: Option<&PathBuf> = None;
    for f in files {
        let dir = f.parent().unwrap_or(Path::new("."));
        match Provenance::read(dir)? {
            None => unrecorded = unrecorded.or(Some(f)),
            Some(p) => match &first {
                None => first = Some((p, f)),
                Some((q, g)) => {
                    if let Some(why) = q.difference(&p) {
                        return Err(format!(
                            "{} and {} were planned differently ({why}); merge only shards of \
                             one study run by one binary",
                            g.display(),
                            f.display()
                        ));
                    }
                }
            },
        }
    }
    match (first, unrecorded) {
        (Some((_, g)), Some(f)) => Err(format!(
            "{} records how it was planned ({}) and {} does not: its rows may come from another \
             revision; re-run that shard with this binary",
            g.display(),
            FILE,
            f.display()
        )),
        (first, _) => Ok(first.map(|(p, _)| p)),
    }
}
