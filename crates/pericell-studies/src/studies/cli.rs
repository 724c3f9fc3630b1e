//! The `pericell study` subcommands: each study's clap arguments (defined
//! beside the study) and the list that registers them. Arguments are what
//! the user typed; [`StudyArgs::study`] checks them into the study.

use super::Study;
use crate::error::RunError;
use crate::sweep::SweepOptions;
use std::path::PathBuf;

/// The flags every study takes.
#[derive(Debug, Clone, clap::Args)]
pub struct CommonArgs {
    /// Study folder (members, tables, figures, <study>.json).
    #[arg(long)]
    pub out: PathBuf,
    /// Print the study's JSON report instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// A study's command-line arguments.
pub trait StudyArgs {
    /// The study they describe.
    type Study: Study;
    /// The common flags.
    fn common(&self) -> &CommonArgs;
    /// The study, its options checked.
    fn study(self) -> Result<Self::Study, RunError>;
    /// How its members run (default: in this process).
    fn sweep(&self) -> SweepOptions {
        SweepOptions::default()
    }
}

/// Code run with the arguments of whichever study was asked for.
pub trait StudyVisitor {
    /// What it returns.
    type Output;
    /// The code, for the study of `args`.
    fn visit<A: StudyArgs>(self, args: A) -> Self::Output;
}

macro_rules! registry {
    ($($(#[doc = $doc:literal])* $variant:ident => $args:ty,)+) => {
        /// The `pericell study` subcommands, one per study.
        #[derive(Debug, clap::Subcommand)]
        pub enum StudyCommand {
            $($(#[doc = $doc])* $variant($args),)+
        }

        impl StudyCommand {
            /// Runs `v` with the chosen study's arguments.
            pub fn dispatch<V: StudyVisitor>(self, v: V) -> V::Output {
                match self {
                    $(Self::$variant(a) => v.visit(a),)+
                }
            }
        }
    };
}

registry! {
    /// Rotate the cell over a range of angles and find the most brittle orientation.
    Orientation => super::orientation::OrientationArgs,
    /// Tension (or the config's path) for several cell and particle sizes (paper Fig. 9a).
    Size => super::size::SizeArgs,
    /// Plane-stress failure envelope from proportional (σxx, σyy) paths (paper Fig. 10).
    Envelope => super::envelope::EnvelopeArgs,
    /// The config's path at several loading rates: the quasi-static limit (paper Fig. 8).
    Rate => super::rate::RateArgs,
    /// E/E_b and ν against G_b/E_b by all methods, and isotropy (paper Figs. 6–7).
    Elastic => super::elastic::ElasticArgs,
    /// Packing fraction against N over seeds and bond directions (paper Fig. 1).
    Packing => super::packing::PackingArgs,
}
