//! `pericell study`: the studies of `pericell_studies::studies`, one
//! subcommand each. Every study runs the same way: its members as a sweep
//! with a progress bar, then its analysis; the table (or, with `--json`,
//! the report) goes to stdout.

use crate::errors::Verdict;
use crate::progress;
use pericell_studies::studies::{
    run_study, Study, StudyArgs, StudyCommand, StudyProgress, StudyVisitor,
};
use pericell_studies::sweep::SweepOptions;

#[derive(clap::Args, Debug)]
pub struct StudyCmd {
    #[command(subcommand)]
    command: StudyCommand,
}

pub fn run(args: StudyCmd) -> anyhow::Result<Verdict> {
    args.command.dispatch(Runner)
}

/// Runs any study's arguments: `pericell batch` too.
pub struct Runner;

impl StudyVisitor for Runner {
    type Output = anyhow::Result<Verdict>;

    fn visit<A: StudyArgs>(self, args: A) -> anyhow::Result<Verdict> {
        let common = args.common().clone();
        let local = args.local();
        let executor = common.executor(args.config_file())?;
        let study = args.study()?;
        let sweep = SweepOptions::with_local(executor.as_ref(), local)?;
        let pb = progress::bar(study.name(), 0);
        let done = run_study(&study, &common.out, &sweep, &mut |p| match p {
            StudyProgress::Members(m) => {
                pb.set_length(m.total as u64);
                pb.set_position(m.done as u64);
                if let Some(name) = &m.last {
                    pb.set_message(format!("{name} done"));
                }
            }
            StudyProgress::Step(s) => pb.set_message(s.to_string()),
        })?;
        pb.finish_and_clear();
        let verdict = if study.trusted(&done.report) {
            Verdict::Trusted
        } else {
            Verdict::Untrusted
        };
        if common.json {
            let json = done.files.last().expect("the study's JSON file");
            out!("{}", std::fs::read_to_string(json)?);
            return Ok(verdict);
        }
        for line in study.lines(&done.report) {
            outln!("{line}");
        }
        outln!("output  {}", common.out.display());
        Ok(verdict)
    }
}
