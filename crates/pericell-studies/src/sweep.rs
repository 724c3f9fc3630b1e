//! A sweep: independent runs ("members"), each a name and a [`RunConfig`],
//! run on the rayon pool and written into `DIR/<name>/` as each finishes.
//!
//! - **Parallelism.** By default ([`SweepOptions::parallel_members`] `None`)
//!   a sweep of several members runs them with `par_iter`, one simulation per
//!   worker, and a sweep of one member runs it alone so that the engine's
//!   inner loops use every thread. The engine gives bitwise-identical results
//!   for any thread count, so the choice changes the wall time only; set
//!   `Some(true)` or `Some(false)` to force one or the other.
//! - **Shared packings.** Members whose `[packing]` is generated (no `file`)
//!   and that ask for the same packing (particles, seed, radius,
//!   polydispersity) get exactly the same spheres: the sweep generates that
//!   packing once, writes it to `DIR/packing.txt` (`DIR/packing-<k>.txt`
//!   when members ask for several different packings) with
//!   [`write_spherepack`], and sets `packing.file` of those members to it.
//! - **Resume.** A member whose `DIR/<name>/summary.json` exists is not run
//!   again; its summary is read back. A finished member whose config differs
//!   from the one recorded in `DIR/sweep.json` is refused
//!   ([`RunError::SweepMismatch`]) rather than mixed into a new study.
//! - **Manifest.** `DIR/sweep.json` ([`SweepManifest`]) lists the shared
//!   packings with their seeds and every member with its config, packing
//!   seed, status and error; it is rewritten atomically whenever a member
//!   finishes.
//! - **Failures.** A member that fails does not stop the others: its status
//!   is `failed`, its error is in the manifest and in [`MemberResult`].

use crate::config::RunConfig;
use crate::run::{load_packing, run_simulation, RunError, RunSummary};
use pericell_io::{write_json, write_spherepack, IoError};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Layout version of `sweep.json`.
pub const SWEEP_VERSION: u32 = 1;

/// One member of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepMember {
    /// Folder name under the sweep folder: letters, digits, `-`, `_`, `.`,
    /// `+`, not starting with a dot.
    pub name: String,
    /// The run.
    pub config: RunConfig,
}

/// How to run a sweep.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SweepOptions {
    /// Run members in parallel (one per worker) or one after the other (each
    /// using the whole pool). `None` (default): in parallel when there is
    /// more than one member.
    pub parallel_members: Option<bool>,
}

impl SweepOptions {
    /// Whether `members` members run in parallel under these options.
    pub fn runs_in_parallel(&self, members: usize) -> bool {
        self.parallel_members.unwrap_or(members > 1)
    }
}

/// State of a member in the manifest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MemberStatus {
    /// Not finished yet.
    Pending,
    /// Run by this invocation.
    Done,
    /// Finished earlier; its summary was read back.
    Resumed,
    /// The run failed (see `error`).
    Failed,
}

/// A generated packing shared by members.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SharedPacking {
    /// The file, inside the sweep folder.
    pub file: PathBuf,
    /// Spheres.
    pub particles: usize,
    /// Generator seed.
    pub seed: u64,
    /// Mean radius (m).
    pub radius: f64,
    /// Relative half-width of the radius distribution.
    pub polydispersity: f64,
}

/// A member as recorded in `sweep.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestMember {
    /// Folder name.
    pub name: String,
    /// The config as given to the sweep (before the shared packing file is
    /// substituted).
    pub config: RunConfig,
    /// The shared packing file it runs on, if its packing is generated.
    pub packing_file: Option<PathBuf>,
    /// Seed of its generated packing; `None` when it reads its own file.
    pub packing_seed: Option<u64>,
    /// Where it stands.
    pub status: MemberStatus,
    /// The error of a failed member.
    pub error: Option<String>,
}

/// `sweep.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepManifest {
    /// Layout version ([`SWEEP_VERSION`]).
    pub version: u32,
    /// Members ran in parallel.
    pub parallel_members: bool,
    /// Generated packings shared by members.
    pub packings: Vec<SharedPacking>,
    /// The members, in the order given.
    pub members: Vec<ManifestMember>,
}

/// The outcome of one member.
#[derive(Debug)]
pub struct MemberResult {
    /// Folder name.
    pub name: String,
    /// Its folder (`DIR/<name>`).
    pub dir: PathBuf,
    /// The config it ran (with the shared packing file substituted).
    pub config: RunConfig,
    /// Done, resumed or failed.
    pub status: MemberStatus,
    /// The summary, or why the run failed.
    pub outcome: Result<RunSummary, RunError>,
}

/// Progress of a sweep.
#[derive(Debug, Clone)]
pub struct SweepProgress {
    /// Members finished (run, resumed or failed).
    pub done: usize,
    /// Members in all.
    pub total: usize,
    /// The member that just finished (`None` for the first call, before any
    /// member runs).
    pub last: Option<String>,
}

/// The result of a sweep: members in the order given.
#[derive(Debug)]
pub struct SweepResult {
    /// One per member.
    pub members: Vec<MemberResult>,
    /// What `sweep.json` holds at the end.
    pub manifest: SweepManifest,
}

fn check_names(members: &[SweepMember]) -> Result<(), RunError> {
    let bad = |reason: String| Err(RunError::InvalidSweep { reason });
    let mut seen = std::collections::BTreeSet::new();
    for m in members {
        let ok_char = |c: char| c.is_ascii_alphanumeric() || "-_.+".contains(c);
        if m.name.is_empty() || m.name.starts_with('.') || !m.name.chars().all(ok_char) {
            return bad(format!(
                "member name `{}` is not a plain folder name (use letters, digits, `-`, `_`, \
                 `.`, `+`, not starting with a dot)",
                m.name
            ));
        }
        if m.name == "packing.txt" || m.name.starts_with("packing-") || m.name == "sweep.json" {
            return bad(format!(
                "member name `{}` is reserved for the sweep's own files",
                m.name
            ));
        }
        if !seen.insert(m.name.as_str()) {
            return bad(format!("member name `{}` appears twice", m.name));
        }
    }
    Ok(())
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, IoError> {
    let text = std::fs::read_to_string(path).map_err(|source| IoError::File {
        action: "read",
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| IoError::Json {
        action: "parse",
        path: path.to_path_buf(),
        source,
        hint: "; delete the file to run that part again",
    })
}

/// Read back the summary of a finished member, if there is one.
pub fn read_summary(member_dir: &Path) -> Result<Option<RunSummary>, RunError> {
    let f = member_dir.join("summary.json");
    if !f.is_file() {
        return Ok(None);
    }
    Ok(Some(read_json(&f)?))
}

type PackingKey = (usize, u64, u64, u64);

fn packing_key(cfg: &RunConfig) -> Option<PackingKey> {
    let p = &cfg.packing;
    p.file.is_none().then_some((
        p.particles,
        p.seed,
        p.radius.to_bits(),
        p.polydispersity.to_bits(),
    ))
}

/// Run `members` into `dir` (created if needed), resuming what a previous
/// run of the same sweep finished. `progress` is called once before any
/// member runs and after each member, from the worker that finished it.
pub fn run_sweep(
    members: &[SweepMember],
    dir: &Path,
    options: &SweepOptions,
    progress: &mut (dyn FnMut(&SweepProgress) + Send),
) -> Result<SweepResult, RunError> {
    check_names(members)?;
    std::fs::create_dir_all(dir).map_err(|source| IoError::File {
        action: "create folder",
        path: dir.to_path_buf(),
        source,
    })?;
    let manifest_path = dir.join("sweep.json");
    let previous: Option<SweepManifest> = if manifest_path.is_file() {
        Some(read_json(&manifest_path)?)
    } else {
        None
    };

    // Finished members must have been run with the same config.
    for m in members {
        if !dir.join(&m.name).join("summary.json").is_file() {
            continue;
        }
        if let Some(prev) = previous
            .as_ref()
            .and_then(|p| p.members.iter().find(|pm| pm.name == m.name))
        {
            if prev.config != m.config {
                return Err(RunError::SweepMismatch {
                    dir: dir.to_path_buf(),
                    name: m.name.clone(),
                });
            }
        }
    }

    // Shared packings, in order of first appearance.
    let mut keys: Vec<PackingKey> = Vec::new();
    for m in members {
        if let Some(k) = packing_key(&m.config) {
            if !keys.contains(&k) {
                keys.push(k);
            }
        }
    }
    let mut packings = Vec::with_capacity(keys.len());
    for (idx, key) in keys.iter().enumerate() {
        let file = if keys.len() == 1 {
            dir.join("packing.txt")
        } else {
            dir.join(format!("packing-{idx}.txt"))
        };
        let cfg = &members
            .iter()
            .find(|m| packing_key(&m.config) == Some(*key))
            .expect("key comes from a member")
            .config;
        let shared = SharedPacking {
            file: file.clone(),
            particles: cfg.packing.particles,
            seed: cfg.packing.seed,
            radius: cfg.packing.radius,
            polydispersity: cfg.packing.polydispersity,
        };
        let reusable = file.is_file()
            && previous.as_ref().is_some_and(|p| {
                p.packings.iter().any(|q| {
                    q.file.file_name() == file.file_name()
                        && (
                            q.particles,
                            q.seed,
                            q.radius.to_bits(),
                            q.polydispersity.to_bits(),
                        ) == *key
                })
            });
        if !reusable {
            let packing = load_packing(cfg)?;
            write_spherepack(&file, &packing)?;
        }
        packings.push(shared);
    }
    let file_of = |cfg: &RunConfig| -> Option<PathBuf> {
        let k = packing_key(cfg)?;
        let i = keys.iter().position(|q| *q == k)?;
        Some(packings[i].file.clone())
    };

    let parallel = options.runs_in_parallel(members.len());
    let manifest = SweepManifest {
        version: SWEEP_VERSION,
        parallel_members: parallel,
        packings: packings.clone(),
        members: members
            .iter()
            .map(|m| ManifestMember {
                name: m.name.clone(),
                config: m.config.clone(),
                packing_file: file_of(&m.config),
                packing_seed: packing_key(&m.config).map(|_| m.config.packing.seed),
                status: MemberStatus::Pending,
                error: None,
            })
            .collect(),
    };
    write_json(&manifest_path, &manifest)?;

    struct Shared<'a> {
        manifest: SweepManifest,
        done: usize,
        progress: &'a mut (dyn FnMut(&SweepProgress) + Send),
        write_error: Option<IoError>,
    }
    let total = members.len();
    let shared = Mutex::new(Shared {
        manifest,
        done: 0,
        progress,
        write_error: None,
    });
    {
        let mut s = shared.lock().expect("no panics while locked");
        (s.progress)(&SweepProgress {
            done: 0,
            total,
            last: None,
        });
    }

    let run_one = |(idx, m): (usize, &SweepMember)| -> MemberResult {
        let member_dir = dir.join(&m.name);
        let mut config = m.config.clone();
        if let Some(f) = file_of(&m.config) {
            config.packing.file = Some(f);
        }
        let (status, outcome) = match read_summary(&member_dir) {
            Ok(Some(s)) => (MemberStatus::Resumed, Ok(s)),
            Err(e) => (MemberStatus::Failed, Err(e)),
            Ok(None) => match run_simulation(&config, &member_dir, &mut |_| {}) {
                Ok(s) => (MemberStatus::Done, Ok(s)),
                Err(e) => (MemberStatus::Failed, Err(e)),
            },
        };
        let mut s = shared.lock().expect("no panics while locked");
        s.done += 1;
        let entry = &mut s.manifest.members[idx];
        entry.status = status;
        entry.error = outcome.as_ref().err().map(|e| e.to_string());
        if let Err(e) = write_json(&manifest_path, &s.manifest) {
            s.write_error.get_or_insert(e);
        }
        let p = SweepProgress {
            done: s.done,
            total,
            last: Some(m.name.clone()),
        };
        (s.progress)(&p);
        MemberResult {
            name: m.name.clone(),
            dir: member_dir,
            config,
            status,
            outcome,
        }
    };
    let results: Vec<MemberResult> = if parallel {
        members.par_iter().enumerate().map(run_one).collect()
    } else {
        members.iter().enumerate().map(run_one).collect()
    };
    let s = shared.into_inner().expect("no panics while locked");
    if let Some(e) = s.write_error {
        return Err(e.into());
    }
    Ok(SweepResult {
        members: results,
        manifest: s.manifest,
    })
}
