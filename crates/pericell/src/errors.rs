//! How a failure leaves the program: one line `error: …` on stderr (and,
//! with `--json`, one object on stdout), and an exit status by kind.
//!
//! Exit statuses: 0 success; 1 an error (bad input, unusable files, a run
//! that failed); 3 the command finished but its result is not to be
//! trusted as is (a run that was not quasi-static, a calibration that did
//! not reach every target) — its outputs are written and say why.

use pericell_core::CoreError;
use pericell_io::IoError;
use pericell_studies::{experiment::ConfigError, RunError};
use serde_json::{json, Value};

/// Exit status of a command that finished with a verdict against its result.
pub const UNTRUSTED: i32 = 3;

/// Whether a finished command's result can be used as is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// It can.
    Trusted,
    /// It finished, but its outputs say why it should not be (exit status
    /// [`UNTRUSTED`]).
    Untrusted,
}

/// The error as one line: each cause appended unless an earlier part
/// already says it, long words cut.
pub fn one_line(e: &anyhow::Error) -> String {
    let mut msg = String::new();
    for cause in e.chain() {
        let text = cause.to_string().replace('\n', " ");
        if !msg.contains(text.trim()) {
            if !msg.is_empty() {
                msg.push_str(": ");
            }
            msg.push_str(text.trim());
        }
    }
    let words: Vec<String> = msg.split(' ').map(|w| cut(w, 80)).collect();
    cut(&words.join(" "), 600)
}

fn cut(s: &str, max: usize) -> String {
    let n = s.chars().count();
    if n <= max {
        return s.to_string();
    }
    let head: String = s.chars().take(max / 2).collect();
    let tail: String = s.chars().skip(n - max / 2).collect();
    format!("{head}…({} characters)…{tail}", n - max)
}

/// `{"error": {"message", "kind", …}}`: the kind of failure and, where the
/// error has them, the config key or the file and line.
pub fn as_json(e: &anyhow::Error, usage: bool) -> Value {
    let mut o = json!({ "message": one_line(e), "kind": if usage { "usage" } else { kind(e) } });
    for cause in e.chain() {
        let config =
            cause
                .downcast_ref::<ConfigError>()
                .or(match cause.downcast_ref::<RunError>() {
                    Some(RunError::Config(c)) => Some(c),
                    _ => None,
                });
        if let Some(ConfigError::Value { key, path, .. }) = config {
            o["key"] = json!(key);
            o["file"] = json!(path);
        }
        if let Some(ConfigError::Parse { path, .. } | ConfigError::Read { path, .. }) = config {
            o["file"] = json!(path);
        }
        if let Some(IoError::SpherePack { path, line, .. }) = cause.downcast_ref::<IoError>() {
            o["file"] = json!(path);
            o["line"] = json!(line);
        }
    }
    json!({ "error": o })
}

/// The kind of a failure: `config`, `input` (a packing or result file),
/// `io`, `resources`, `locked`, `unstable`, `model`, `study`, `run`.
fn kind(e: &anyhow::Error) -> &'static str {
    for cause in e.chain() {
        if let Some(k) = cause
            .downcast_ref::<RunError>()
            .map(run_kind)
            .or_else(|| cause.downcast_ref::<ConfigError>().map(|_| "config"))
            .or_else(|| cause.downcast_ref::<IoError>().map(io_kind))
            .or_else(|| cause.downcast_ref::<CoreError>().map(core_kind))
        {
            return k;
        }
    }
    "run"
}

fn run_kind(r: &RunError) -> &'static str {
    match r {
        RunError::Core(c) => core_kind(c),
        RunError::Io(io) => io_kind(io),
        RunError::Config(_) => "config",
        RunError::Static(_) | RunError::InvalidRun { .. } => "model",
        RunError::InvalidStudy { .. } | RunError::InvalidSweep { .. } => "study",
        _ => "run",
    }
}

fn io_kind(io: &IoError) -> &'static str {
    match io {
        IoError::SpherePack { .. } | IoError::InvalidPacking { .. } | IoError::Table { .. } => {
            "input"
        }
        IoError::Locked { .. } => "locked",
        IoError::Core(c) => core_kind(c),
        _ => "io",
    }
}

fn core_kind(c: &CoreError) -> &'static str {
    match c {
        CoreError::TooLarge { .. } => "resources",
        CoreError::Unstable { .. } | CoreError::NotRelaxed { .. } => "unstable",
        _ => "model",
    }
}
