//! The Slurm executor: a sweep's members as one `sbatch --array` job whose
//! tasks run `pericell member run DIR INDEX…` on the cluster, each member
//! writing its own result and status into its folder (a shared filesystem
//! holds the sweep folder). The submitting process only polls `squeue` for
//! pending/running/gone and reads the members' status files (no `sacct`:
//! clusters without an accounting database have none).
//!
//! Files in `DIR/slurm/`: `array-<n>.sh` (the job script of submission n,
//! kept so it can be read or resubmitted by hand), `tasks-<n>.txt` (the
//! member indices of each array task, one line per task), `<job>_<task>.out`
//! (each task's log) and `jobs.json` (every submission: job id and
//! members), so a restarted process finds an array still in the queue and
//! waits for it instead of submitting its members again.

use super::executor::{Done, Executor};
use super::task::{clear_status, status_of};
use super::ExecutorConfig;
use super::SweepManifest;
use crate::error::{invalid, io_err, RunError};
use pericell_io::{write_json, write_text_atomic};
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Set (by a Ctrl-C handler) to make a waiting Slurm executor cancel its
/// array and return, leaving the folder resumable.
pub static STOP: AtomicBool = AtomicBool::new(false);

/// Whether a Slurm executor is waiting on the queue now (a Ctrl-C handler
/// then sets [`STOP`] instead of ending the process).
pub static WAITING: AtomicBool = AtomicBool::new(false);

/// The executor.
#[derive(Debug, Clone)]
pub struct Slurm {
    /// How to submit.
    pub settings: ExecutorConfig,
    /// The `pericell` program the tasks run (this one, by default).
    pub program: PathBuf,
}

/// One submission, as recorded in `jobs.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Submission {
    /// Slurm job id of the array.
    pub job: String,
    /// Member indices per array task.
    pub tasks: Vec<Vec<usize>>,
}

impl Slurm {
    /// Submits to Slurm with `settings`, tasks running this program.
    pub fn new(settings: ExecutorConfig) -> Result<Self, RunError> {
        // Settings built in code (Python, a library user) are checked too:
        // they go into a script that a scheduler executes.
        settings.check(Path::new("[executor]"))?;
        let program = std::env::current_exe()
            .map_err(|e| invalid(format!("cannot find the pericell program: {e}")))?;
        Ok(Self { settings, program })
    }

    /// The `sbatch` arguments of a submission whose tasks are listed in
    /// `tasks` (paths are arguments, not script lines, so any folder name
    /// works).
    fn sbatch_args(&self, dir: &Path, count: usize) -> Vec<String> {
        let s = &self.settings;
        let limit = s.max_running.map_or(String::new(), |k| format!("%{k}"));
        vec![
            "--parsable".into(),
            format!("--array=0-{}{limit}", count - 1),
            format!("--output={}", dir.join("slurm").join("%A_%a.out").display()),
            format!("--chdir={}", dir.display()),
        ]
    }

    /// The job script of a submission: resources, then the task's members.
    /// Paths are quoted for bash and refused with a control character (a
    /// newline would end a line of the script and start a command).
    fn script(&self, dir: &Path, tasks: &Path, args: &[String]) -> Result<String, RunError> {
        for (what, p) in [
            ("the output folder", dir),
            ("the pericell program", &self.program),
        ] {
            let text = p.display().to_string();
            if text.chars().any(char::is_control) {
                return Err(crate::error::usage(format!(
                    "{what} `{}` has a control character (a newline?): Slurm's job script \
                     cannot hold it safely; use a plain folder name",
                    text.escape_debug()
                )));
            }
        }
        let s = &self.settings;
        let mut lines = vec![
            "#!/bin/bash".to_string(),
            format!(
                "# Submitted by pericell as: sbatch {} <this file>",
                args.join(" ")
            ),
            "#SBATCH --job-name=pericell".to_string(),
            format!("#SBATCH --cpus-per-task={}", s.cpus_per_member),
        ];
        let opt =
            |flag: &str, v: &Option<String>| v.as_ref().map(|v| format!("#SBATCH --{flag}={v}"));
        lines.extend(opt("partition", &s.partition));
        lines.extend(opt("mem", &s.memory));
        lines.extend(opt("account", &s.account));
        if let Some(m) = s.minutes_per_member {
            let total = (m * s.members_per_task as f64).ceil().max(1.0);
            lines.push(format!("#SBATCH --time={total}"));
        }
        lines.extend(s.sbatch_args.iter().map(|a| format!("#SBATCH {a}")));
        lines.push(format!(
            "members=$(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" {})",
            quote(&tasks.display().to_string())
        ));
        lines.push(format!(
            "exec {} --threads {} member run {} $members",
            quote(&self.program.display().to_string()),
            s.cpus_per_member,
            quote(&dir.display().to_string())
        ));
        Ok(lines.join("\n") + "\n")
    }

    /// Writes the script and task list of `members` and submits them.
    fn submit(&self, dir: &Path, members: &[usize], n: usize) -> Result<Submission, RunError> {
        let sd = dir.join("slurm");
        let tasks: Vec<Vec<usize>> = members
            .chunks(self.settings.members_per_task)
            .map(<[usize]>::to_vec)
            .collect();
        let list = sd.join(format!("tasks-{n}.txt"));
        let text: String = tasks
            .iter()
            .map(|t| t.iter().map(usize::to_string).collect::<Vec<_>>().join(" ") + "\n")
            .collect();
        write_text_atomic(&list, &text)?;
        let args = self.sbatch_args(dir, tasks.len());
        let script = sd.join(format!("array-{n}.sh"));
        write_text_atomic(&script, &self.script(dir, &list, &args)?)?;
        let mut all: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_ref()).collect();
        all.push(script.as_os_str());
        let out = run("sbatch", &all)?;
        let job = out.trim().split(';').next().unwrap_or("").to_string();
        if job.is_empty() {
            return Err(invalid(format!("sbatch printed no job id: `{out}`")));
        }
        tracing::info!(
            job = job.as_str(),
            tasks = tasks.len(),
            "submitted to Slurm"
        );
        Ok(Submission { job, tasks })
    }

    /// Waits for `sub`, reporting each of its members in `open` to `done`
    /// as its status file appears (a member's own error is final: the same
    /// inputs fail the same way). Returns the members whose task ended
    /// without a status: killed, out of time or memory, a node lost.
    fn wait(
        &self,
        dir: &Path,
        manifest: &SweepManifest,
        sub: &Submission,
        open: &mut BTreeSet<usize>,
        done: Done<'_>,
    ) -> Result<Vec<usize>, RunError> {
        WAITING.store(true, Ordering::SeqCst);
        let result = self.poll(dir, manifest, sub, open, done);
        WAITING.store(false, Ordering::SeqCst);
        result
    }

    fn poll(
        &self,
        dir: &Path,
        manifest: &SweepManifest,
        sub: &Submission,
        open: &mut BTreeSet<usize>,
        done: Done<'_>,
    ) -> Result<Vec<usize>, RunError> {
        let mut lost = Vec::new();
        // Once the array has left the queue, a status file may still be on
        // its way through a network filesystem's cache: wait this long for
        // it before calling the member failed.
        let grace = Duration::from_secs_f64((3.0 * self.settings.poll_seconds).max(5.0));
        let mut gone_since: Option<Instant> = None;
        loop {
            if STOP.load(Ordering::SeqCst) {
                let _ = run("scancel", &[sub.job.as_ref()]);
                return Err(RunError::Cancelled {
                    dir: dir.to_path_buf(),
                    job: sub.job.clone(),
                });
            }
            if active_tasks(&sub.job)? == 0 {
                gone_since.get_or_insert_with(Instant::now);
            }
            let give_up = gone_since.is_some_and(|t| t.elapsed() >= grace);
            for &i in sub.tasks.iter().flatten() {
                if !open.contains(&i) {
                    continue;
                }
                let member_dir = dir.join(&manifest.members[i].name);
                match status_of(&member_dir, log(dir, sub, i)) {
                    Some(outcome) => {
                        open.remove(&i);
                        done(i, outcome);
                    }
                    None if give_up => {
                        open.remove(&i);
                        lost.push(i);
                    }
                    None => {}
                }
            }
            let mine_open = sub.tasks.iter().flatten().any(|i| open.contains(i));
            if !mine_open {
                return Ok(lost);
            }
            std::thread::sleep(Duration::from_secs_f64(self.settings.poll_seconds));
        }
    }
}

/// `s` as one word for bash.
fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// The log of member `i`'s array task.
fn log(dir: &Path, sub: &Submission, i: usize) -> PathBuf {
    let task = sub.tasks.iter().position(|t| t.contains(&i)).unwrap_or(0);
    dir.join("slurm").join(format!("{}_{task}.out", sub.job))
}

/// The last non-empty line of a log (Slurm writes why it killed a task
/// there, e.g. `CANCELLED … DUE TO TIME LIMIT`).
fn last_line(log: &Path) -> Option<String> {
    let text = std::fs::read_to_string(log).ok()?;
    let line = text.lines().rev().find(|l| !l.trim().is_empty())?;
    Some(line.trim().chars().take(200).collect())
}

/// Runs a Slurm command; its stdout, or an error with its stderr.
fn run(program: &str, args: &[&std::ffi::OsStr]) -> Result<String, RunError> {
    let out = Command::new(program).args(args).output().map_err(|e| {
        invalid(format!(
            "cannot run `{program}` ({e}); the Slurm executor needs the Slurm commands on the PATH"
        ))
    })?;
    if !out.status.success() {
        return Err(invalid(format!(
            "`{program}` failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// Array tasks of `job` still pending or running (0 once the job has left
/// the queue, or was purged from it).
fn active_tasks(job: &str) -> Result<usize, RunError> {
    let out = Command::new("squeue")
        .args(["-h", "-r", "-j", job, "-o", "%i|%T"])
        .output()
        .map_err(|e| invalid(format!("cannot run `squeue`: {e}")))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        if err.contains("Invalid job id") {
            return Ok(0);
        }
        return Err(invalid(format!("`squeue` failed: {}", err.trim())));
    }
    Ok(String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| !l.trim().is_empty())
        .count())
}

/// The submissions of `DIR/slurm/jobs.json`.
fn read_jobs(path: &Path) -> Result<Vec<Submission>, RunError> {
    if !path.is_file() {
        return Ok(Vec::new());
    }
    Ok(pericell_io::read_json(path)?)
}

impl Executor for Slurm {
    fn name(&self) -> &'static str {
        "slurm"
    }

    fn execute(
        &self,
        dir: &Path,
        manifest: &SweepManifest,
        todo: &[usize],
        done: Done<'_>,
    ) -> Result<(), RunError> {
        // Tasks start elsewhere: every path they see is absolute.
        let dir = &std::fs::canonicalize(dir).map_err(io_err("find", dir))?;
        let sd = dir.join("slurm");
        std::fs::create_dir_all(&sd).map_err(io_err("create folder", &sd))?;
        let jobs_path = sd.join("jobs.json");
        let mut jobs = read_jobs(&jobs_path)?;
        let mut open: BTreeSet<usize> = todo.iter().copied().collect();
        // An array a previous process left in the queue: wait for it.
        if let Some(last) = jobs.last().cloned() {
            if active_tasks(&last.job)? > 0 {
                let mut attached: BTreeSet<usize> = open
                    .iter()
                    .copied()
                    .filter(|i| last.tasks.iter().flatten().any(|j| j == i))
                    .collect();
                let waited = attached.clone();
                tracing::info!(
                    job = last.job.as_str(),
                    "waiting for the array already queued"
                );
                let failed = self.wait(dir, manifest, &last, &mut attached, done)?;
                open.retain(|i| !waited.contains(i) || failed.contains(i));
            }
        }
        let mut attempt = 0;
        while !open.is_empty() {
            let members: Vec<usize> = open.iter().copied().collect();
            for &i in &members {
                clear_status(&dir.join(&manifest.members[i].name))?;
            }
            let sub = self.submit(dir, &members, jobs.len())?;
            jobs.push(sub.clone());
            write_json(&jobs_path, &jobs)?;
            let lost = self.wait(dir, manifest, &sub, &mut open, done)?;
            if lost.is_empty() {
                break;
            }
            if attempt >= self.settings.retries {
                for i in lost {
                    let log = log(dir, &sub, i);
                    let reason = format!(
                        "its Slurm task ended without a result ({})",
                        last_line(&log).unwrap_or_else(|| "no log".into())
                    );
                    let name = manifest.members[i].name.clone();
                    done(i, Err(RunError::MemberFailed { name, reason, log }));
                }
                break;
            }
            attempt += 1;
            tracing::warn!(
                "{} member(s) left no result on Slurm; submitting them again ({attempt} of {})",
                lost.len(),
                self.settings.retries
            );
            open = lost.into_iter().collect();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(text: &str) -> ExecutorConfig {
        toml::from_str(text).unwrap()
    }

    /// A script of hostile but legal paths parses (`bash -n`), runs its
    /// program with the paths as plain words and runs nothing else.
    #[test]
    fn hostile_paths_stay_words_of_the_job_script() {
        let base = std::env::temp_dir().join(format!("pericell-slurm-{}", std::process::id()));
        let sentinel = base.join("SENTINEL");
        let dir = base.join(format!(
            "a b'c\"d$(touch {0})`touch {0}`;touch {0}",
            sentinel.display()
        ));
        std::fs::create_dir_all(&dir).unwrap();
        let tasks = dir.join("tasks.txt");
        std::fs::write(&tasks, "3 4\n").unwrap();
        let s = settings("kind = \"slurm\"\npartition = \"short\"\nsbatch_args = [\"--qos=x\"]\n");
        let slurm = Slurm {
            settings: s,
            program: PathBuf::from("/bin/echo"),
        };
        let args = slurm.sbatch_args(&dir, 1);
        let text = slurm.script(&dir, &tasks, &args).unwrap();
        let script = base.join("array.sh");
        std::fs::write(&script, &text).unwrap();
        let check = Command::new("bash")
            .arg("-n")
            .arg(&script)
            .status()
            .unwrap();
        assert!(check.success(), "{text}");
        let out = Command::new("bash")
            .arg(&script)
            .env("SLURM_ARRAY_TASK_ID", "0")
            .output()
            .unwrap();
        let said = String::from_utf8_lossy(&out.stdout);
        assert_eq!(
            said.trim(),
            format!("--threads 1 member run {} 3 4", dir.display()),
            "{text}"
        );
        assert!(!sentinel.exists(), "the script ran a command of a path");
        let _ = std::fs::remove_dir_all(&base);
    }

    #[test]
    fn control_characters_never_reach_a_script() {
        let e = Slurm::new(settings("partition = \"a\\nb\"\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("executor.partition"), "{e}");
        for bad in [
            "memory = \"4G; rm -rf x\"",
            "account = \"a b\"",
            "sbatch_args = [\"--qos=a\\n#SBATCH --uid=0\"]",
            "sbatch_args = [\"touch x\"]",
        ] {
            assert!(Slurm::new(settings(bad)).is_err(), "{bad}");
        }
        let slurm = Slurm {
            settings: settings(""),
            program: PathBuf::from("/bin/echo"),
        };
        let dir = Path::new("/tmp/a\nrm -rf b");
        let e = slurm
            .script(dir, Path::new("/tmp/t.txt"), &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("control character"), "{e}");
    }
}
