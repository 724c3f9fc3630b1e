//! Full-state checkpoints: a restored engine continues bitwise the same.
//!
//! Everything that a step reads is stored (cell transformation, particles,
//! bonds with their carried branch and shear, law states, energies, the
//! pending trapezoidal work term, step count and `dt`); masses, inertias
//! and the adjacency lists are rebuilt deterministically. Particles and
//! bonds are stored in the engine's own numbering, together with that
//! numbering, so the restored engine sums in the same order. The serialization
//! format must round-trip `f64` exactly (JSON via `serde_json` needs its
//! `float_roundtrip` feature; binary formats do so anyway).

use super::{
    bond::{BondData, BondOut},
    cell_motion::CellMotion,
    energy::Energies,
    engine::{Engine, Pending},
    order::Numbering,
    params::DemParams,
    state::{join_bonds, split_bonds, Adjacency, Particles, Scratch},
};
use crate::{law::BondLaw, CoreError};
use serde::{de::DeserializeOwned, Deserialize, Serialize};

/// Format version of [`Checkpoint`].
pub const CHECKPOINT_VERSION: u32 = 2;

/// Serializable full state of an [`Engine`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(bound(serialize = "L: Serialize", deserialize = "L: DeserializeOwned"))]
pub struct Checkpoint<L: BondLaw> {
    /// Format version.
    pub version: u32,
    /// Bond law.
    pub law: L,
    /// Engine parameters.
    pub params: DemParams,
    /// Cell.
    pub cell: CellMotion,
    /// Particles (without derived masses), in the engine's numbering.
    pub particles: Particles,
    /// Bonds, in the engine's order and numbering.
    pub bonds: Vec<BondData>,
    /// Law states, in the engine's bond order.
    pub states: Vec<L::State>,
    numbering: Numbering,
    /// Time step.
    pub dt: f64,
    /// Energies.
    pub energies: Energies,
    /// Steps done.
    pub steps: u64,
    pending: Option<Pending>,
    fresh_velocities: bool,
}

impl<L: BondLaw> Engine<L> {
    /// The full state, to serialize.
    pub fn checkpoint(&self) -> Checkpoint<L> {
        Checkpoint {
            version: CHECKPOINT_VERSION,
            law: self.law.clone(),
            params: self.params,
            cell: self.cell.clone(),
            particles: self.particles.clone(),
            bonds: join_bonds(&self.bonds, &self.hist),
            states: self.states.clone(),
            numbering: self.numbering.clone(),
            dt: self.dt,
            energies: self.energies,
            steps: self.steps,
            pending: self.pending,
            fresh_velocities: self.fresh_velocities,
        }
    }

    /// An engine that continues exactly where `c` was taken.
    pub fn restore(c: Checkpoint<L>) -> Result<Self, CoreError> {
        if c.version != CHECKPOINT_VERSION {
            return Err(CoreError::InvalidCheckpoint(format!(
                "version {} but this build reads version {CHECKPOINT_VERSION}; rerun from the start",
                c.version
            )));
        }
        c.params.validate()?;
        let n = c.particles.s.len();
        let p = &c.particles;
        if p.v.len() != n || p.w.len() != n || p.radius.len() != n {
            return Err(CoreError::InvalidCheckpoint(
                "particle arrays differ in length; the file is corrupt".into(),
            ));
        }
        if c.states.len() != c.bonds.len()
            || c.bonds
                .iter()
                .any(|b| b.i as usize >= n || b.j as usize >= n)
        {
            return Err(CoreError::InvalidCheckpoint(
                "bonds do not fit the particles; the file is corrupt".into(),
            ));
        }
        if !c.numbering.fits(n, c.bonds.len()) {
            return Err(CoreError::InvalidCheckpoint(
                "the particle or bond numbering does not fit; the file is corrupt".into(),
            ));
        }
        if !(c.dt.is_finite() && c.dt > 0.0) {
            return Err(CoreError::InvalidCheckpoint(format!(
                "time step {} is not positive",
                c.dt
            )));
        }
        let (bonds, hist) = split_bonds(&c.bonds).ok_or_else(|| {
            CoreError::InvalidCheckpoint(
                "bond image shifts are not whole numbers in −128..=127; the file is corrupt".into(),
            )
        })?;
        drop(c.bonds);
        let adjacency =
            Adjacency::from_ends(n, bonds.iter().map(|b| (b.i, b.j))).ok_or_else(|| {
                CoreError::InvalidCheckpoint(
                    "bonds are not sorted by their first particle; the file is corrupt".into(),
                )
            })?;
        let mut particles = c.particles;
        particles.set_density(c.params.density);
        Ok(Self {
            law: c.law,
            params: c.params,
            cell: c.cell,
            adjacency,
            numbering: c.numbering,
            scratch: Scratch {
                bond_out: vec![BondOut::default(); bonds.len()],
                ..Default::default()
            },
            particles,
            bonds,
            hist,
            states: c.states,
            dt: c.dt,
            energies: c.energies,
            steps: c.steps,
            pending: c.pending,
            fresh_velocities: c.fresh_velocities,
        })
    }
}
