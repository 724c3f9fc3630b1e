//! A batch: one run per row of a parameter table — the base config with
//! the row's values set (`--set` semantics: dotted keys, bare names meaning
//! `model.<name>`) — run as a sweep, resumable, one summary per row. This
//! is what a sampler (GrainLearning, a design of experiments) needs.
//!
//! **Tables.** `plain`: whitespace- or comma-separated text, `#` comments,
//! a header of config keys (a column `name` names the rows, else
//! `row-0000`, …); `grainlearning`: GrainLearning's `*_Samples.txt`
//! (`!OMP_NUM_THREADS description key p1 p2 …`, rows named by their
//! description).
//!
//! **Outputs** besides the members' folders: `batch.csv` (a row per member:
//! name, parameters, peak, strains, energies, verdict, error),
//! `batch.json` ([`BatchReport`]); with the `grainlearning` format,
//! `<description>_sim.txt` (header `# <obs…>`, one row per driving strain
//! of `[output] at`, `nan` where the run did not get there or failed) and
//! `<description>_param.txt` (`# p1 p2 …` and the row's values), the files
//! GrainLearning's `IODynamicSystem` reads.

use super::{fmt_opt, Study};
use crate::error::RunError;
use crate::experiment::{Override, RunConfig, RunSummary};
use crate::sweep::{MemberResult, SweepMember};
use pericell_io::{SeriesRow, TableWriter};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The layout of a parameter table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum TableFormat {
    /// A header of config keys, whitespace or commas.
    #[default]
    Plain,
    /// GrainLearning's `*_Samples.txt`.
    Grainlearning,
}

/// A parameter table: its keys, and per row a name and its values (as
/// written, TOML).
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterTable {
    /// Dotted config keys, one per value column.
    pub keys: Vec<String>,
    /// Per row: its name and its values as written.
    pub rows: Vec<(String, Vec<String>)>,
}

fn table_error(path: &Path, line: usize, reason: String) -> RunError {
    RunError::Parse {
        path: path.to_path_buf(),
        reason: format!("line {line}: {reason}"),
    }
}

/// A bare name is a `[model]` key.
fn dotted(name: &str) -> String {
    if name.contains('.') {
        name.to_string()
    } else {
        format!("model.{name}")
    }
}

impl ParameterTable {
    /// Reads `path` in `format`.
    pub fn read(path: &Path, format: TableFormat) -> Result<Self, RunError> {
        let text = pericell_io::read_input_text(path, pericell_io::InputKind::Table)?;
        let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
        let lines = text
            .lines()
            .enumerate()
            .map(|(k, l)| (k + 1, l.trim()))
            .filter(|(_, l)| {
                let comment = format == TableFormat::Plain && l.starts_with('#');
                !l.is_empty() && !comment
            });
        let split = |l: &str| -> Vec<String> {
            let sep = |c: char| c == ',' || c.is_whitespace();
            l.split(sep)
                .filter(|t| !t.is_empty())
                .map(|t| number_unquoted(t).to_string())
                .collect()
        };
        let mut lines = lines.map(|(k, l)| (k, split(l)));
        let (hl, header) = lines
            .next()
            .ok_or_else(|| table_error(path, 1, "the table is empty".into()))?;
        let header: Vec<String> = header.iter().map(|h| unquoted(h).to_string()).collect();
        let (skip, name_col) = match format {
            TableFormat::Plain => (0, header.iter().position(|h| h == "name")),
            TableFormat::Grainlearning => {
                if !header.first().is_some_and(|h| h.starts_with('!')) || header.len() < 4 {
                    return Err(table_error(
                        path,
                        hl,
                        "not a GrainLearning table: the header must be `!OMP_NUM_THREADS \
                         description key <parameters…>`"
                            .into(),
                    ));
                }
                (3, Some(1))
            }
        };
        let keep = |k: usize| k >= skip && Some(k) != name_col;
        let keys: Vec<String> = (0..header.len())
            .filter(|&k| keep(k))
            .map(|k| dotted(&header[k]))
            .collect();
        check_keys(&keys).map_err(|reason| table_error(path, hl, reason))?;
        let mut names = std::collections::HashMap::new();
        let mut rows = Vec::new();
        for (i, (ln, cols)) in lines.enumerate() {
            if cols.len() != header.len() {
                return Err(table_error(
                    path,
                    ln,
                    format!(
                        "{} values, but the header has {} columns",
                        cols.len(),
                        header.len()
                    ),
                ));
            }
            let name = name_col.map_or_else(|| format!("row-{i:04}"), |c| cols[c].clone());
            if let Some(reason) = crate::sweep::refuse_member_name(&name) {
                return Err(table_error(path, ln, reason));
            }
            if let Some(first) = names.insert(name.clone(), ln) {
                return Err(table_error(
                    path,
                    ln,
                    format!(
                        "row name `{name}` is also the name of line {first}: each row needs a \
                         name of its own (its folder and files)"
                    ),
                ));
            }
            rows.push((
                name,
                (0..cols.len())
                    .filter(|&k| keep(k))
                    .map(|k| cols[k].clone())
                    .collect(),
            ));
        }
        if rows.is_empty() {
            return Err(table_error(
                path,
                hl,
                "the table has a header but no rows".into(),
            ));
        }
        Ok(Self { keys, rows })
    }
}

/// A quoted number (a spreadsheet's CSV) as the number; anything else as
/// written (`"x"` stays a TOML string).
fn number_unquoted(t: &str) -> &str {
    let inner = unquoted(t);
    if inner.len() < t.len() && inner.parse::<f64>().is_ok() {
        inner
    } else {
        t
    }
}

/// `t` without one pair of surrounding quotes (a spreadsheet's CSV header).
fn unquoted(t: &str) -> &str {
    for q in ['"', '\''] {
        if let Some(inner) = t.strip_prefix(q).and_then(|r| r.strip_suffix(q)) {
            return inner;
        }
    }
    t
}

/// A header of dotted config keys, each once.
fn check_keys(keys: &[String]) -> Result<(), String> {
    let mut seen = std::collections::BTreeSet::new();
    for k in keys {
        let ok = k
            .split('.')
            .all(|p| !p.is_empty() && p.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'));
        if !ok {
            return Err(format!(
                "column `{}` is not a config key (e.g. eps0, model.eps0, loading.orientation)",
                k.escape_debug()
            ));
        }
        if !seen.insert(k.as_str()) {
            return Err(format!(
                "column `{k}` appears twice in the header; keep one (a bare name means \
                 model.<name>)"
            ));
        }
    }
    Ok(())
}

/// One row of the batch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchRow {
    /// Member (folder) name.
    pub name: String,
    /// Its values, key by key, as written in the table.
    pub parameters: Vec<(String, String)>,
    /// Its run summary (`None` when it failed or its config was refused).
    pub summary: Option<RunSummary>,
    /// Why it has no summary.
    pub error: Option<String>,
}

/// `batch.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchReport {
    /// The table's format.
    pub format: TableFormat,
    /// Observed columns written to GrainLearning's `_sim.txt` files.
    pub observed: Vec<String>,
    /// Rows that failed (no summary).
    pub failed: usize,
    /// Per row, in the table's order.
    pub rows: Vec<BatchRow>,
}

/// A row of the plan: name, values, and its config or why it was refused.
type PlannedRow = (String, Vec<(String, String)>, Result<RunConfig, String>);

/// The batch: a base config, its table and what to observe.
#[derive(Debug, Clone)]
pub struct BatchStudy {
    format: TableFormat,
    observed: Vec<String>,
    /// The driving strains of `[output] at`.
    at: Vec<f64>,
    /// Per row: name, values, and its config or why it was refused.
    plan: Vec<PlannedRow>,
}

impl BatchStudy {
    /// The batch of `table` over `base`; `observed` are `series.csv`
    /// columns (with or without their unit) for GrainLearning's files. A row
    /// whose config is refused becomes a failed row, not an error.
    pub fn new(
        base: &RunConfig,
        table: ParameterTable,
        format: TableFormat,
        observed: Vec<String>,
    ) -> Result<Self, RunError> {
        if let Some(o) = observed
            .iter()
            .find(|o| pericell_io::series::column(o).is_none())
        {
            return Err(crate::error::invalid(format!(
                "`{o}` is not a column of series.csv (e.g. drive_stress, stress_yy, kinetic)"
            )));
        }
        if format == TableFormat::Grainlearning && base.output.at.is_empty() {
            return Err(crate::error::invalid(
                "GrainLearning's files hold the run on the observation grid: give --at or \
                 --at-file (the first column of GrainLearning's observation file)",
            ));
        }
        let plan = table
            .rows
            .into_iter()
            .map(|(name, values)| {
                let params: Vec<(String, String)> =
                    table.keys.iter().cloned().zip(values).collect();
                let config = row_config(base, &params, &name);
                (name, params, config)
            })
            .collect();
        Ok(Self {
            format,
            observed,
            at: base.output.at.clone(),
            plan,
        })
    }
}

/// `base` with a row's values set.
fn row_config(
    base: &RunConfig,
    params: &[(String, String)],
    name: &str,
) -> Result<RunConfig, String> {
    let label = format!("row `{name}`");
    let overrides = params
        .iter()
        .map(|(k, v)| format!("{k}={v}").parse::<Override>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| format!("{label}: {e}"))?;
    base.with_overrides_from(&overrides, Path::new(&label))
        .map_err(|e| e.to_string())
}

impl Study for BatchStudy {
    type Report = BatchReport;

    fn name(&self) -> &'static str {
        "batch"
    }

    fn members(&self) -> Result<Vec<SweepMember>, RunError> {
        Ok(self
            .plan
            .iter()
            .filter_map(|(name, _, c)| {
                c.as_ref().ok().map(|config| SweepMember {
                    name: name.clone(),
                    config: config.clone(),
                })
            })
            .collect())
    }

    fn analyse(
        &self,
        members: &[MemberResult],
        _dir: &Path,
        _progress: &mut dyn FnMut(&str),
    ) -> Result<BatchReport, RunError> {
        let mut ran = members.iter();
        let rows: Vec<BatchRow> = self
            .plan
            .iter()
            .map(|(name, params, config)| {
                let (summary, error) = match config {
                    Err(e) => (None, Some(e.clone())),
                    Ok(_) => {
                        let m = ran.next().expect("one member per accepted row");
                        (
                            m.summary().cloned(),
                            m.outcome.as_ref().err().map(|e| e.to_string()),
                        )
                    }
                };
                BatchRow {
                    name: name.clone(),
                    parameters: params.clone(),
                    summary,
                    error,
                }
            })
            .collect();
        Ok(BatchReport {
            format: self.format,
            observed: self.observed.clone(),
            failed: rows.iter().filter(|r| r.summary.is_none()).count(),
            rows,
        })
    }

    fn outputs(
        &self,
        report: &BatchReport,
        _members: &[MemberResult],
        dir: &Path,
    ) -> Result<Vec<PathBuf>, RunError> {
        let mut files = vec![write_table(report, dir)?];
        if self.format == TableFormat::Grainlearning {
            for r in &report.rows {
                files.extend(grainlearning_files(r, &self.observed, &self.at, dir)?);
            }
        }
        Ok(files)
    }

    fn trusted(&self, report: &BatchReport) -> bool {
        report.failed == 0
            && report
                .rows
                .iter()
                .all(|r| r.summary.as_ref().is_some_and(RunSummary::trusted))
    }

    fn lines(&self, report: &BatchReport) -> Vec<String> {
        let mut out = vec![format!(
            "{:<28} {:>12} {:>12}  verdict",
            "row", "peak (MPa)", "peak strain"
        )];
        for r in &report.rows {
            let s = r.summary.as_ref();
            let verdict = match (s, &r.error) {
                (Some(s), _) if s.truncated => "stopped at max_steps before the peak".to_string(),
                (Some(s), _) if !s.quasi_static => "not quasi-static".to_string(),
                (Some(_), _) => "ok".into(),
                (None, Some(e)) => format!("failed: {e}"),
                (None, None) => "failed".into(),
            };
            out.push(format!(
                "{:<28} {:>12} {:>12}  {verdict}",
                r.name,
                s.map_or("—".into(), |s| format!("{:.4}", s.peak_stress / 1e6)),
                s.map_or("—".into(), |s| format!("{:.4e}", s.peak_strain)),
            ));
        }
        out.push(format!(
            "{} rows, {} failed",
            report.rows.len(),
            report.failed
        ));
        out
    }
}

fn write_table(report: &BatchReport, dir: &Path) -> Result<PathBuf, RunError> {
    let path = dir.join("batch.csv");
    let keys: Vec<&str> = report
        .rows
        .first()
        .map(|r| r.parameters.iter().map(|p| p.0.as_str()).collect())
        .unwrap_or_default();
    let mut header = vec!["name"];
    header.extend(&keys);
    header.extend([
        "peak_stress_Pa",
        "peak_strain",
        "strain_at_20_post_peak",
        "dissipated_energy_density_J_per_m3",
        "quasi_static",
        "stop",
        "error",
    ]);
    let mut t = TableWriter::create(&path, &header)?;
    for r in &report.rows {
        let s = r.summary.as_ref();
        let mut rec = vec![r.name.clone()];
        rec.extend(r.parameters.iter().map(|p| p.1.clone()));
        rec.extend([
            fmt_opt(s.map(|s| s.peak_stress)),
            fmt_opt(s.map(|s| s.peak_strain)),
            fmt_opt(s.and_then(|s| s.strain_at_20_post_peak)),
            fmt_opt(s.map(|s| s.dissipated_energy_density)),
            s.map_or(String::new(), |s| s.quasi_static.to_string()),
            s.map_or("failed", |s| s.stop.name()).to_string(),
            r.error.clone().unwrap_or_default(),
        ]);
        t.write_record(&rec)?;
    }
    Ok(path)
}

/// `<name>_sim.txt` (a row per strain of `at`, `nan` where the run has
/// no state) and `<name>_param.txt` of one row.
fn grainlearning_files(
    r: &BatchRow,
    observed: &[String],
    at: &[f64],
    dir: &Path,
) -> Result<Vec<PathBuf>, RunError> {
    let cols: Vec<usize> = observed
        .iter()
        .map(|o| pericell_io::series::column(o).expect("checked at construction"))
        .collect();
    let states: Vec<Option<&SeriesRow>> = (0..at.len())
        .map(|k| r.summary.as_ref()?.at.get(k)?.state.as_ref())
        .collect();
    let mut sim = format!("# {}\n", observed.join(" "));
    for state in states {
        let line: Vec<String> = cols
            .iter()
            .map(|&c| state.map_or("nan".to_string(), |s| format!("{:.10e}", s.values()[c])))
            .collect();
        sim.push_str(&line.join(" "));
        sim.push('\n');
    }
    let names: Vec<&str> = r
        .parameters
        .iter()
        .map(|p| p.0.rsplit('.').next().unwrap_or(&p.0))
        .collect();
    let values: Vec<&str> = r.parameters.iter().map(|p| p.1.as_str()).collect();
    let param = format!("# {}\n{}\n", names.join(" "), values.join(" "));
    let (fs, fp) = (
        dir.join(format!("{}_sim.txt", r.name)),
        dir.join(format!("{}_param.txt", r.name)),
    );
    pericell_io::write_text_atomic(&fs, &sim)?;
    pericell_io::write_text_atomic(&fp, &param)?;
    Ok(vec![fs, fp])
}

#[cfg(feature = "cli")]
pub use args::BatchArgs;

#[cfg(feature = "cli")]
mod args {
    use super::*;
    use crate::experiment::OutputLevel;
    use crate::studies::{AtArgs, CommonArgs, StudyArgs};
    use crate::sweep::Local;

    /// `pericell batch`.
    #[derive(Debug, clap::Args)]
    pub struct BatchArgs {
        /// Base config (TOML; `-` reads it from standard input).
        config: PathBuf,
        #[command(flatten)]
        common: CommonArgs,
        /// The parameter table: a row per run, a column per config key.
        #[arg(long)]
        table: PathBuf,
        /// Its layout.
        #[arg(long, value_enum, default_value_t = TableFormat::Plain)]
        format: TableFormat,
        /// Runs at a time (default: one per worker thread).
        #[arg(long)]
        jobs: Option<usize>,
        #[command(flatten)]
        at: AtArgs,
        /// series.csv columns written to GrainLearning's _sim.txt files.
        #[arg(long, value_delimiter = ',', default_value = "drive_stress")]
        obs: Vec<String>,
        /// What each run writes: summary (default), series or full.
        #[arg(long, value_enum, default_value_t = OutputLevel::Summary)]
        outputs: OutputLevel,
    }

    impl StudyArgs for BatchArgs {
        type Study = BatchStudy;
        fn common(&self) -> &CommonArgs {
            &self.common
        }
        fn local(&self) -> Local {
            Local {
                parallel_members: Some(true),
                threads: self
                    .jobs
                    .map(|j| j.min(pericell_core::resources::thread_cap())),
            }
        }
        fn config_file(&self) -> Option<&Path> {
            Some(&self.config)
        }
        fn study(self) -> Result<BatchStudy, RunError> {
            if let Some(j) = self.jobs {
                crate::sweep::capped_threads("--jobs", j)?;
            }
            let mut base = self.common.config(&self.config)?;
            base.output.level = self.outputs;
            if let Some(at) = self.at.strains()? {
                base.output.at = at;
            }
            let table = ParameterTable::read(&self.table, self.format)?;
            BatchStudy::new(&base, table, self.format, self.obs)
        }
    }
}
