//! A sweep: independent runs ("members"), each a name and a
//! [`RunConfig`], written into `DIR/<name>/`; a member is done when its
//! folder holds a `summary.json`.
//!
//! - **Executor.** Where members run is the [`Executor`]'s business
//!   ([`Local`]: this process, one simulation per worker thread, or one
//!   after the other when a single member is to run, so the engine's
//!   inner loops use every thread). Everything a member needs is in the
//!   sweep folder, so any executor can run it.
//! - **Shared packings.** Members whose `[packing]` is generated (no
//!   `file`) and that ask for the same packing (particles, seed, radius,
//!   polydispersity) get exactly the same spheres: the sweep generates that
//!   packing once into `DIR/packing.txt` (`DIR/packing-<k>.txt` when
//!   members ask for several) and runs those members on it.
//! - **Paths.** The files a sweep records (shared packings) are relative to
//!   the sweep folder, and so is a member's relative `packing.file`, so a
//!   sweep folder can be moved and resumed.
//! - **Resume.** A member whose `DIR/<name>/summary.json` exists is not run
//!   again; its summary is read back. A finished member whose config differs
//!   from the one recorded in `DIR/sweep.json` is refused
//!   ([`RunError::SweepMismatch`]) rather than mixed into a new study.
//! - **Manifest.** `DIR/sweep.json` ([`SweepManifest`]) lists the shared
//!   packings and every member with its config, packing, status and error;
//!   it is rewritten atomically whenever a member finishes.
//! - **Executor settings.** A member's `[executor]` table is dropped: where
//!   it runs does not change its result, so it is not part of its config.
//! - **Failures.** A member that fails does not stop the others: its status
//!   is `failed`, its error is in the manifest and in [`MemberResult`].

mod executor;
mod member;
mod resume;
mod settings;
pub mod slurm;
mod task;

pub use executor::{capped_threads, Done, Executor, Local};
pub use member::{drive_curve, peak_row, MemberResult};
pub use resume::{member_dir, FinishedMembers};
pub use settings::{ExecutorConfig, ExecutorKind};
pub use slurm::Slurm;
pub use task::{run_members, status_of, TaskStatus, STATUS_FILE};

use crate::error::{create_dir, RunError};
use crate::experiment::{load_packing, RunConfig, RunSummary};
use pericell_io::{write_json, write_spherepack, IoError};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// Layout version of `sweep.json`.
pub const SWEEP_VERSION: u32 = 2;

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
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Where the members run. Default: [`Local`] with its defaults.
    pub executor: Arc<dyn Executor>,
}

impl Default for SweepOptions {
    fn default() -> Self {
        Self::local(None)
    }
}

impl SweepOptions {
    /// In this process; `parallel_members` as in [`Local`].
    pub fn local(parallel_members: Option<bool>) -> Self {
        Self {
            executor: Arc::new(Local {
                parallel_members,
                threads: None,
            }),
        }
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
    /// The file, relative to the sweep folder.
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
    /// The shared packing file it runs on (relative to the sweep folder), if
    /// its packing is generated.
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
    /// The executor that ran the members of the last invocation.
    pub executor: String,
    /// Generated packings shared by members.
    pub packings: Vec<SharedPacking>,
    /// The members, in the order given.
    pub members: Vec<ManifestMember>,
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

/// The config member `m` of the sweep in `dir` runs: its shared packing
/// substituted, a relative packing file resolved against `dir`.
pub fn member_config(m: &ManifestMember, dir: &Path) -> RunConfig {
    let mut config = m.config.clone();
    if let Some(f) = &m.packing_file {
        config.packing.file = Some(f.clone());
    }
    if let Some(f) = &config.packing.file {
        if f.is_relative() {
            config.packing.file = Some(dir.join(f));
        }
    }
    config
}

/// Extensions of the files pericell writes beside a sweep's members
/// (tables, reports, figures, scripts, logs): a member of such a name would
/// clash with them.
const FILE_EXTENSIONS: [&str; 14] = [
    "csv", "json", "html", "png", "svg", "txt", "toml", "sh", "out", "md", "py", "vtu", "pvd",
    "lock",
];

/// Why `name` cannot be a member's folder name, if it cannot.
pub fn refuse_member_name(name: &str) -> Option<String> {
    let ok_char = |c: char| c.is_ascii_alphanumeric() || "-_.+".contains(c);
    if name.is_empty() || name.starts_with('.') || !name.chars().all(ok_char) || name.len() > 200 {
        return Some(format!(
            "member name `{}` is not a plain folder name (use up to 200 letters, digits, `-`, \
             `_`, `.`, `+`, not starting with a dot)",
            name.escape_debug()
        ));
    }
    let ext = name.rsplit_once('.').map(|(_, e)| e.to_ascii_lowercase());
    let reserved = name == "slurm"
        || name.starts_with("packing-")
        || ext.is_some_and(|e| FILE_EXTENSIONS.contains(&e.as_str()));
    reserved.then(|| {
        format!(
            "member name `{name}` is reserved: the sweep's own files and folders (`slurm`, \
             `packing-*`, names ending in .csv, .json, .txt, …) sit beside the members; \
             rename the row"
        )
    })
}

/// Names that are not folder names, or appear twice: the reason.
fn check_names<'a>(names: impl IntoIterator<Item = &'a str>) -> Result<(), String> {
    let mut seen = std::collections::BTreeSet::new();
    for name in names {
        if let Some(reason) = refuse_member_name(name) {
            return Err(reason);
        }
        if !seen.insert(name) {
            return Err(format!("member name `{name}` appears twice"));
        }
    }
    Ok(())
}

impl SweepManifest {
    /// `DIR/sweep.json`, its member names checked (they become paths).
    pub fn read(dir: &Path) -> Result<Self, RunError> {
        let m: Self = pericell_io::read_json(&dir.join("sweep.json"))?;
        check_names(m.members.iter().map(|m| m.name.as_str())).map_err(|e| {
            RunError::InvalidSweep {
                reason: format!("{}: {e}", dir.join("sweep.json").display()),
            }
        })?;
        Ok(m)
    }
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

/// Finished members must have been run with the same config.
fn check_resumable(
    members: &[SweepMember],
    dir: &Path,
    previous: Option<&SweepManifest>,
) -> Result<(), RunError> {
    let Some(prev) = previous else {
        return Ok(());
    };
    let before: std::collections::HashMap<&str, &ManifestMember> =
        prev.members.iter().map(|m| (m.name.as_str(), m)).collect();
    for m in members {
        if !dir
            .join(&m.name)
            .join(crate::experiment::SUMMARY_FILE)
            .is_file()
        {
            continue;
        }
        if let Some(pm) = before.get(m.name.as_str()) {
            if pm.config != m.config {
                return Err(RunError::SweepMismatch {
                    dir: dir.to_path_buf(),
                    name: m.name.clone(),
                });
            }
        }
    }
    Ok(())
}

/// The shared packings of `members`, in order of first appearance,
/// generated unless the previous run left the same one.
fn shared_packings(
    members: &[SweepMember],
    dir: &Path,
    previous: Option<&SweepManifest>,
) -> Result<Vec<SharedPacking>, RunError> {
    let mut keys: Vec<PackingKey> = Vec::new();
    for k in members.iter().filter_map(|m| packing_key(&m.config)) {
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    let mut packings = Vec::with_capacity(keys.len());
    for (idx, key) in keys.iter().enumerate() {
        let file = if keys.len() == 1 {
            PathBuf::from("packing.txt")
        } else {
            PathBuf::from(format!("packing-{idx}.txt"))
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
        let reusable = dir.join(&file).is_file()
            && previous.is_some_and(|p| {
                p.packings
                    .iter()
                    .any(|q| q.file == file && packing_key_of(q) == *key)
            });
        if !reusable {
            write_spherepack(dir.join(&file), &load_packing(cfg)?)?;
        }
        packings.push(shared);
    }
    Ok(packings)
}

fn packing_key_of(q: &SharedPacking) -> PackingKey {
    (
        q.particles,
        q.seed,
        q.radius.to_bits(),
        q.polydispersity.to_bits(),
    )
}

/// The manifest of `members` before any runs: shared packings assigned,
/// every member pending.
fn manifest_of(
    members: &[SweepMember],
    packings: Vec<SharedPacking>,
    executor: &str,
) -> SweepManifest {
    let file_of = |cfg: &RunConfig| {
        let k = packing_key(cfg)?;
        packings
            .iter()
            .find(|p| packing_key_of(p) == k)
            .map(|p| p.file.clone())
    };
    let members = members
        .iter()
        .map(|m| ManifestMember {
            name: m.name.clone(),
            config: m.config.clone(),
            packing_file: file_of(&m.config),
            packing_seed: packing_key(&m.config).map(|_| m.config.packing.seed),
            status: MemberStatus::Pending,
            error: None,
        })
        .collect();
    SweepManifest {
        version: SWEEP_VERSION,
        executor: executor.to_string(),
        packings,
        members,
    }
}

/// Prepares `dir` for `members`: checks names and resumability, writes the
/// shared packings and `sweep.json`. Returns the manifest.
pub fn prepare_sweep(
    members: &[SweepMember],
    dir: &Path,
    executor: &str,
) -> Result<SweepManifest, RunError> {
    check_names(members.iter().map(|m| m.name.as_str()))
        .map_err(|reason| RunError::InvalidSweep { reason })?;
    create_dir(dir)?;
    let manifest_path = dir.join("sweep.json");
    let previous: Option<SweepManifest> = if manifest_path.is_file() {
        Some(SweepManifest::read(dir)?)
    } else {
        None
    };
    check_resumable(members, dir, previous.as_ref())?;
    let packings = shared_packings(members, dir, previous.as_ref())?;
    let manifest = manifest_of(members, packings, executor);
    write_json(&manifest_path, &manifest)?;
    Ok(manifest)
}

/// Run `members` into `dir` (created if needed), resuming what a previous
/// run of the same sweep finished. `progress` is called once before any
/// member runs and after each member, from the thread that saw it finish.
pub fn run_sweep(
    members: &[SweepMember],
    dir: &Path,
    options: &SweepOptions,
    progress: &mut (dyn FnMut(&SweepProgress) + Send),
) -> Result<SweepResult, RunError> {
    let executor = &options.executor;
    let _lock = pericell_io::FolderLock::acquire(dir, "a pericell sweep")?;
    let manifest = prepare_sweep(members, dir, executor.name())?;
    let total = members.len();
    let configs: Vec<RunConfig> = manifest
        .members
        .iter()
        .map(|m| member_config(m, dir))
        .collect();
    // Every finished member is checked before anything runs.
    let mut finished = FinishedMembers::default();
    let mut found = Vec::with_capacity(total);
    for m in &manifest.members {
        found.push(match finished.summary(dir, m) {
            Err(e @ (RunError::ForeignResult { .. } | RunError::InvalidSweep { .. })) => {
                return Err(e)
            }
            other => other,
        });
    }
    let recorder = Recorder {
        path: dir.join("sweep.json"),
        state: Mutex::new(Recording {
            manifest,
            outcomes: (0..total).map(|_| None).collect(),
            done: 0,
            progress,
            write_error: None,
            written: Written::now(),
        }),
    };
    recorder.report_start(total);
    let mut todo = Vec::new();
    for (i, f) in found.into_iter().enumerate() {
        match f {
            Ok(Some(s)) => recorder.record(i, MemberStatus::Resumed, Ok(s)),
            Ok(None) => todo.push(i),
            Err(e) => recorder.record(i, MemberStatus::Failed, Err(e)),
        }
    }
    let manifest_now = recorder.manifest();
    executor.execute(dir, &manifest_now, &todo, &|i, outcome| {
        let status = if outcome.is_ok() {
            MemberStatus::Done
        } else {
            MemberStatus::Failed
        };
        recorder.record(i, status, outcome);
    })?;
    let mut r = recorder.state.into_inner().expect("no panics while locked");
    if let Err(e) = write_json(dir.join("sweep.json"), &r.manifest) {
        r.write_error.get_or_insert(e);
    }
    if let Some(e) = r.write_error {
        return Err(e.into());
    }
    let results = r
        .outcomes
        .into_iter()
        .zip(members.iter().zip(configs))
        .map(|(o, (m, config))| {
            let (status, outcome) = o.unwrap_or_else(|| {
                (
                    MemberStatus::Failed,
                    Err(RunError::InvalidSweep {
                        reason: format!("the executor did not report member `{}`", m.name),
                    }),
                )
            });
            MemberResult {
                name: m.name.clone(),
                dir: dir.join(&m.name),
                config,
                status,
                outcome,
            }
        })
        .collect();
    Ok(SweepResult {
        members: results,
        manifest: r.manifest,
    })
}

type Outcome = (MemberStatus, Result<RunSummary, RunError>);

/// What the sweep learns while its members finish.
struct Recording<'a> {
    manifest: SweepManifest,
    outcomes: Vec<Option<Outcome>>,
    done: usize,
    progress: &'a mut (dyn FnMut(&SweepProgress) + Send),
    write_error: Option<IoError>,
    written: Written,
}

/// When `sweep.json` was last written, and with how many members done.
/// It is rewritten after 1 % of the members or 5 s, whichever comes first
/// (and at the end), so its bookkeeping costs time linear in the members:
/// rewriting all of it after every member made a 10,000-row batch
/// quadratic. A member's own folder is what a resume trusts.
struct Written {
    at: std::time::Instant,
    done: usize,
}

impl Written {
    fn now() -> Self {
        Self {
            at: std::time::Instant::now(),
            done: 0,
        }
    }

    /// Whether to rewrite the manifest with `done` of `total` members done.
    fn due(&self, done: usize, total: usize) -> bool {
        done == total
            || done - self.done >= (total / 100).max(1)
            || self.at.elapsed() >= std::time::Duration::from_secs(5)
    }
}

/// Records outcomes into the manifest (rewritten each time) and reports
/// progress; shared by the executor's threads.
struct Recorder<'a> {
    path: PathBuf,
    state: Mutex<Recording<'a>>,
}

impl Recorder<'_> {
    fn report_start(&self, total: usize) {
        let mut s = self.state.lock().expect("no panics while locked");
        (s.progress)(&SweepProgress {
            done: 0,
            total,
            last: None,
        });
    }

    fn manifest(&self) -> SweepManifest {
        self.state
            .lock()
            .expect("no panics while locked")
            .manifest
            .clone()
    }

    fn record(&self, i: usize, status: MemberStatus, outcome: Result<RunSummary, RunError>) {
        let mut s = self.state.lock().expect("no panics while locked");
        s.done += 1;
        let entry = &mut s.manifest.members[i];
        entry.status = status;
        entry.error = outcome.as_ref().err().map(|e| e.to_string());
        let name = entry.name.clone();
        if s.written.due(s.done, s.outcomes.len()) {
            if let Err(e) = write_json(&self.path, &s.manifest) {
                s.write_error.get_or_insert(e);
            }
            s.written = Written {
                at: std::time::Instant::now(),
                done: s.done,
            };
        }
        s.outcomes[i] = Some((status, outcome));
        let p = SweepProgress {
            done: s.done,
            total: s.outcomes.len(),
            last: Some(name),
        };
        (s.progress)(&p);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The manifest is rewritten about a hundred times however many
    /// members finish quickly: linear, not quadratic, in the members.
    #[test]
    fn the_manifest_is_rewritten_in_batches() {
        for total in [1, 7, 100, 10_000] {
            let mut w = Written::now();
            let mut writes = 0;
            for done in 1..=total {
                if w.due(done, total) {
                    writes += 1;
                    w = Written {
                        at: std::time::Instant::now(),
                        done,
                    };
                }
            }
            assert!(
                writes <= 101 && writes >= total.min(100),
                "{total}: {writes}"
            );
        }
    }

    #[test]
    fn member_names_that_clash_or_leave_the_folder_are_refused() {
        for bad in [
            "",
            ".x",
            "../x",
            "a/b",
            "a b",
            "slurm",
            "batch.csv",
            "x.JSON",
            "packing-2",
        ] {
            assert!(refuse_member_name(bad).is_some(), "{bad}");
        }
        for good in ["row-0001", "eps0_1e-4", "Iter0_Sample_3", "a.b+c", "v1.5"] {
            assert_eq!(refuse_member_name(good), None, "{good}");
        }
    }
}
