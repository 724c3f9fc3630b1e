//! Parameters of the DEM engine, with documented defaults.

use crate::{BondKinematics, CoreError};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Numerical parameters of the quasi-static DEM engine.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DemParams {
    /// Particle density ρ (kg/m³). Default 2500. Runs are quasi-static, so
    /// density may be scaled: quasi-staticity is set by the number of steps
    /// per unit strain, and `dt ∝ √ρ`.
    pub density: f64,
    /// Cundall local damping coefficient λ ∈ [0, 1). Default 0.8 (strong,
    /// for quasi-static runs); 0 conserves energy.
    pub damping: f64,
    /// Time-step safety factor applied to the step of
    /// [`DemParams::timestep`]. Default 0.5.
    pub safety: f64,
    /// Which step the safety factor multiplies. Default the stability
    /// limit of the bonds.
    #[serde(default)]
    pub timestep: TimestepRule,
    /// Kinetic energy above `instability_factor × (input + stored energy)`
    /// after [`DemParams::instability_grace_steps`] steps is reported as an
    /// instability. Default 100.
    pub instability_factor: f64,
    /// Steps before the kinetic-energy check starts. Default 2 (from rest,
    /// `K/U ~ (ω dt)² ≤ 1` in the first steps, far below the factor).
    pub instability_grace_steps: u64,
    /// How bonds turn motion into shear and forces into torques. Default
    /// mid-branch (the paper); `Yade` is YADE's `ScGeom`.
    #[serde(default)]
    pub kinematics: BondKinematics,
    /// Which velocity's sign the damping opposes. Default the half-step
    /// velocity.
    #[serde(default)]
    pub damping_sign: DampingSign,
}

/// The step the time-step safety factor multiplies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum TimestepRule {
    /// `2/ω_max` of the actual bond stiffnesses, masses and inertias
    /// (Gershgorin bound, see `timestep`).
    #[default]
    Stable,
    /// YADE's `PWaveTimeStep()`: `min r √(ρ/E_b)` over the spheres, which
    /// ignores the coordination and `G_b` (YADE's concrete scripts use 0.4
    /// of it).
    PWave,
}

/// The velocity whose sign the Cundall damping force opposes, per
/// component: `F_d = −λ |F| sgn(v*)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum DampingSign {
    /// `v* = v_{n−½}`, the velocity of the last half step.
    #[default]
    HalfStep,
    /// `v* = v_{n−½} + ½ dt F/m`, the velocity predicted at the step, as
    /// YADE's `NewtonIntegrator` does (and `ω + ½ dt T/I` for rotations).
    Predicted,
}

impl Default for DemParams {
    fn default() -> Self {
        Self {
            density: 2500.0,
            damping: 0.8,
            safety: 0.5,
            timestep: TimestepRule::Stable,
            instability_factor: 100.0,
            instability_grace_steps: 2,
            kinematics: BondKinematics::MidBranch,
            damping_sign: DampingSign::HalfStep,
        }
    }
}

impl DemParams {
    /// Checks the admissible ranges; the error names the parameter.
    pub fn validate(&self) -> Result<(), CoreError> {
        let bad = |name, value, reason| {
            Err(CoreError::InvalidParameter {
                name,
                value,
                reason,
            })
        };
        if !(self.density.is_finite() && self.density > 0.0) {
            return bad("density", self.density, "ρ must be positive (kg/m³)");
        }
        if !(0.0..1.0).contains(&self.damping) {
            return bad("damping", self.damping, "λ must be in [0, 1)");
        }
        if !(self.safety > 0.0 && self.safety <= 1.0) {
            return bad(
                "safety",
                self.safety,
                "the time-step safety factor must be in (0, 1] (above 1 the step is unstable)",
            );
        }
        if !(self.instability_factor.is_finite() && self.instability_factor > 1.0) {
            return bad(
                "instability_factor",
                self.instability_factor,
                "must be a finite number > 1",
            );
        }
        Ok(())
    }
}
