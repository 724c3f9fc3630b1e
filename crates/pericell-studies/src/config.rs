//! Run configuration (TOML). Every key has a default except the packing;
//! unknown keys are errors; values are checked and a bad one is reported
//! with its key. Units: SI, angles in degrees.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The config layout version this build reads.
pub const CONFIG_VERSION: u32 = 1;

/// A configuration error; the message names the file and key.
#[derive(Debug, Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    /// TOML syntax, an unknown key or a wrong type (toml names the key and line).
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    /// A value out of range.
    #[error("{path}: `{key}` = {value}: {reason}")]
    Value {
        path: PathBuf,
        key: String,
        value: String,
        reason: String,
    },
}

/// The whole run configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Layout version; must be 1.
    pub version: u32,
    /// Where the spheres come from.
    pub packing: PackingConfig,
    /// Bonds and their law.
    #[serde(default)]
    pub model: ModelConfig,
    /// The loading path.
    #[serde(default)]
    pub loading: LoadingConfig,
    /// Engine settings.
    #[serde(default)]
    pub engine: EngineConfig,
    /// What to write.
    #[serde(default)]
    pub output: OutputConfig,
}

/// `[packing]`: a file, or a generated packing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PackingConfig {
    /// YADE SpherePack text file, relative to the config file. If absent, a
    /// packing is generated from `particles`, `seed`, `radius`, `polydispersity`.
    #[serde(default)]
    pub file: Option<PathBuf>,
    /// Spheres to generate. Default 2000.
    #[serde(default = "d_particles")]
    pub particles: usize,
    /// Seed of the generator. Default 1.
    #[serde(default = "d_seed")]
    pub seed: u64,
    /// Mean radius (m). Default 1e-3.
    #[serde(default = "d_radius")]
    pub radius: f64,
    /// Relative half-width of the radius distribution. Default 0.
    #[serde(default)]
    pub polydispersity: f64,
}

/// `[model]`: interaction ratio and the six micro-parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// Interaction ratio I_r ≥ 1. Default 1.5.
    #[serde(default = "d_ir")]
    pub interaction_ratio: f64,
    /// Bond normal modulus E_b (Pa). Default 30e9.
    #[serde(default = "d_young")]
    pub young_bond: f64,
    /// Shear ratio α = G_b/E_b. Default 0.2.
    #[serde(default = "d_alpha")]
    pub shear_ratio: f64,
    /// Elastic limit tensile strain ε0. Default 1e-4.
    #[serde(default = "d_eps0")]
    pub eps0: f64,
    /// Tensile strain at full damage εf. Default 1e-3.
    #[serde(default = "d_epsf")]
    pub epsf: f64,
    /// Initial shear cohesion c0 (Pa). Default 5e6.
    #[serde(default = "d_c0")]
    pub cohesion: f64,
    /// Friction angle φ (degrees). Default 30.
    #[serde(default = "d_phi")]
    pub friction_angle: f64,
    /// Particle density (kg/m³); may be scaled, runs are quasi-static. Default 2500.
    #[serde(default = "d_density")]
    pub density: f64,
}

/// Loading presets (paper §4.2, §5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// ε_xx grows, the five other stresses are zero.
    UniaxialTension,
    /// ε_xx decreases, the five other stresses are zero.
    UniaxialCompression,
    /// γ_xy grows, the other stresses are zero.
    SimpleShear,
    /// ε_xx = −ε_yy grows, the other stresses are zero.
    PureShear,
    /// Equal compressive normal strains, zero shear stress.
    Hydrostatic,
    /// Plane stress σ_zz = 0, shears zero, stress along the direction at
    /// `stress_angle` in the (σ_xx, σ_yy) plane (0° tension along x, 180°
    /// compression, 225° equibiaxial compression), driven by the strain along
    /// that direction.
    Biaxial,
    /// The path given in `[loading.custom]`.
    Custom,
}

/// What one component of a custom path prescribes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ComponentKind {
    /// The strain component (Mandel: shear components are √2 ε_ij).
    Strain,
    /// The stress component (Mandel: shear components are √2 σ_ij), Pa.
    Stress,
}

/// One component of a custom path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CustomComponent {
    /// Strain or stress prescribed.
    pub kind: ComponentKind,
    /// `[progress, value]` knots, progress increasing; constant before the
    /// first, linear extrapolation after the last.
    pub knots: Vec<[f64; 2]>,
}

/// `[loading.custom]`: a basis of Mandel space (rows, orthonormal; the
/// Cartesian basis if absent) and six components. The progress parameter
/// advances by `1/steps_per_unit_strain` per step and the run ends at
/// progress `final_strain`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CustomPath {
    /// Basis vectors as rows, in Mandel form (xx, yy, zz, √2yz, √2zx, √2xy).
    #[serde(default)]
    pub basis: Option<[[f64; 6]; 6]>,
    /// The six components, in basis order.
    pub components: Vec<CustomComponent>,
}

/// `[loading]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadingConfig {
    /// Path preset. Default uniaxial-tension.
    #[serde(default = "d_preset")]
    pub preset: Preset,
    /// Rotation of the cell about z (degrees) before loading. Default 0.
    #[serde(default)]
    pub orientation: f64,
    /// Axis of a general rotation (with `orientation` as its angle). Default [0, 0, 1].
    #[serde(default = "d_axis")]
    pub rotation_axis: [f64; 3],
    /// Final value of the driving strain (its sign follows the preset). Default 2e-3.
    #[serde(default = "d_final")]
    pub final_strain: f64,
    /// Steps per unit driving strain (sets quasi-staticity). Default 2e7.
    #[serde(default = "d_rate")]
    pub steps_per_unit_strain: f64,
    /// Stop after the peak once the driving stress is below this fraction of
    /// the peak (0 disables). Default 0.2.
    #[serde(default = "d_stop")]
    pub stop_fraction: f64,
    /// Step limit. Default 2 000 000.
    #[serde(default = "d_max_steps")]
    pub max_steps: usize,
    /// Direction of the biaxial preset's stress in the (σ_xx, σ_yy) plane
    /// (degrees). Default 225 (equibiaxial compression).
    #[serde(default = "d_stress_angle")]
    pub stress_angle: f64,
    /// The path of preset "custom".
    #[serde(default)]
    pub custom: Option<CustomPath>,
}

/// `[engine]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EngineConfig {
    /// Cundall damping coefficient on fluctuation velocities, in [0, 1). Default 0.8.
    #[serde(default = "d_damping")]
    pub damping: f64,
    /// Fraction of the critical time step used, in (0, 1]. Default 0.5.
    #[serde(default = "d_safety")]
    pub timestep_safety: f64,
}

/// `[output]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputConfig {
    /// A CSV row every this many steps. Default 100.
    #[serde(default = "d_every")]
    pub every: usize,
    /// Write VTK files at the peak and at the end. Default true.
    #[serde(default = "d_true")]
    pub vtk: bool,
    /// Draw the stress–strain plot (PNG and SVG). Default true.
    #[serde(default = "d_true")]
    pub plot: bool,
}

fn d_particles() -> usize {
    2000
}
fn d_seed() -> u64 {
    1
}
fn d_radius() -> f64 {
    1e-3
}
fn d_ir() -> f64 {
    1.5
}
fn d_young() -> f64 {
    30e9
}
fn d_alpha() -> f64 {
    0.2
}
fn d_eps0() -> f64 {
    1e-4
}
fn d_epsf() -> f64 {
    1e-3
}
fn d_c0() -> f64 {
    5e6
}
fn d_phi() -> f64 {
    30.0
}
fn d_density() -> f64 {
    2500.0
}
fn d_preset() -> Preset {
    Preset::UniaxialTension
}
fn d_axis() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}
fn d_final() -> f64 {
    2e-3
}
fn d_rate() -> f64 {
    2e7
}
fn d_stop() -> f64 {
    0.2
}
fn d_max_steps() -> usize {
    2_000_000
}
fn d_stress_angle() -> f64 {
    225.0
}
fn d_damping() -> f64 {
    0.8
}
fn d_safety() -> f64 {
    0.5
}
fn d_every() -> usize {
    100
}
fn d_true() -> bool {
    true
}

impl Default for ModelConfig {
    fn default() -> Self {
        toml::from_str("").expect("defaults")
    }
}
impl Default for LoadingConfig {
    fn default() -> Self {
        toml::from_str("").expect("defaults")
    }
}
impl Default for EngineConfig {
    fn default() -> Self {
        toml::from_str("").expect("defaults")
    }
}
impl Default for OutputConfig {
    fn default() -> Self {
        toml::from_str("").expect("defaults")
    }
}

impl RunConfig {
    /// Read and check a config file; a relative packing file is resolved
    /// against the config's folder.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let mut cfg = Self::parse(&text, path)?;
        if let Some(f) = &cfg.packing.file {
            if f.is_relative() {
                let base = path.parent().unwrap_or(Path::new("."));
                cfg.packing.file = Some(base.join(f));
            }
        }
        Ok(cfg)
    }

    /// Parse and check config text; `path` only labels errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ConfigError> {
        let cfg: RunConfig = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.to_path_buf(),
            message: e.to_string().replace('\n', " ").trim().to_string(),
        })?;
        cfg.validate(path)?;
        Ok(cfg)
    }

    /// Check every value's range.
    pub fn validate(&self, path: &Path) -> Result<(), ConfigError> {
        let bad = |key: &str, value: String, reason: &str| {
            Err(ConfigError::Value {
                path: path.to_path_buf(),
                key: key.to_string(),
                value,
                reason: reason.to_string(),
            })
        };
        if self.version != CONFIG_VERSION {
            return bad(
                "version",
                self.version.to_string(),
                "this pericell reads config version 1",
            );
        }
        let p = &self.packing;
        if p.file.is_none() {
            if p.particles < 50 {
                return bad(
                    "packing.particles",
                    p.particles.to_string(),
                    "use at least 50",
                );
            }
            if !(p.radius.is_finite() && p.radius > 0.0) {
                return bad(
                    "packing.radius",
                    p.radius.to_string(),
                    "must be positive (m)",
                );
            }
            if !(0.0..=0.5).contains(&p.polydispersity) {
                return bad(
                    "packing.polydispersity",
                    p.polydispersity.to_string(),
                    "must be in [0, 0.5]",
                );
            }
        }
        let m = &self.model;
        let pos = |key: &str, v: f64| -> Result<(), ConfigError> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                bad(key, v.to_string(), "must be positive")
            }
        };
        if !(m.interaction_ratio.is_finite() && m.interaction_ratio >= 1.0) {
            return bad(
                "model.interaction_ratio",
                m.interaction_ratio.to_string(),
                "must be ≥ 1",
            );
        }
        pos("model.young_bond", m.young_bond)?;
        pos("model.eps0", m.eps0)?;
        pos("model.density", m.density)?;
        if !(m.shear_ratio.is_finite() && m.shear_ratio >= 0.0) {
            return bad(
                "model.shear_ratio",
                m.shear_ratio.to_string(),
                "must be ≥ 0",
            );
        }
        if !(m.epsf.is_finite() && m.epsf > m.eps0) {
            return bad("model.epsf", m.epsf.to_string(), "must exceed model.eps0");
        }
        if !(m.cohesion.is_finite() && m.cohesion >= 0.0) {
            return bad("model.cohesion", m.cohesion.to_string(), "must be ≥ 0 (Pa)");
        }
        if !(0.0..90.0).contains(&m.friction_angle) {
            return bad(
                "model.friction_angle",
                m.friction_angle.to_string(),
                "must be in [0, 90) degrees",
            );
        }
        let l = &self.loading;
        if !(l.final_strain.is_finite() && l.final_strain > 0.0 && l.final_strain < 0.5) {
            return bad(
                "loading.final_strain",
                l.final_strain.to_string(),
                "must be in (0, 0.5); its sign follows the preset",
            );
        }
        if !(l.steps_per_unit_strain.is_finite() && l.steps_per_unit_strain >= 1e3) {
            return bad(
                "loading.steps_per_unit_strain",
                l.steps_per_unit_strain.to_string(),
                "must be at least 1000 (quasi-static runs need 10⁵–10⁷)",
            );
        }
        if !(0.0..1.0).contains(&l.stop_fraction) {
            return bad(
                "loading.stop_fraction",
                l.stop_fraction.to_string(),
                "must be in [0, 1)",
            );
        }
        if !l.orientation.is_finite() {
            return bad(
                "loading.orientation",
                l.orientation.to_string(),
                "must be finite",
            );
        }
        let ax = l.rotation_axis;
        if ax.iter().map(|v| v * v).sum::<f64>() <= 0.0 || ax.iter().any(|v| !v.is_finite()) {
            return bad(
                "loading.rotation_axis",
                format!("{ax:?}"),
                "must be a non-zero vector",
            );
        }
        if !l.stress_angle.is_finite() {
            return bad(
                "loading.stress_angle",
                l.stress_angle.to_string(),
                "must be finite",
            );
        }
        if l.preset == Preset::Custom {
            let Some(c) = &l.custom else {
                return bad(
                    "loading.custom",
                    "missing".into(),
                    "preset \"custom\" needs a [loading.custom] table with six components",
                );
            };
            if c.components.len() != 6 {
                return bad(
                    "loading.custom.components",
                    c.components.len().to_string(),
                    "give exactly six components (one per basis vector)",
                );
            }
            for (k, comp) in c.components.iter().enumerate() {
                let ok = !comp.knots.is_empty()
                    && comp.knots.windows(2).all(|w| w[1][0] > w[0][0])
                    && comp.knots.iter().flatten().all(|v| v.is_finite());
                if !ok {
                    return bad(
                        &format!("loading.custom.components[{k}].knots"),
                        format!("{:?}", comp.knots),
                        "need at least one [progress, value] pair, progress strictly increasing",
                    );
                }
            }
            if let Some(b) = c.basis {
                let q = nalgebra::Matrix6::from_fn(|i, j| b[i][j]);
                let err = (q * q.transpose() - nalgebra::Matrix6::identity())
                    .abs()
                    .max();
                if err > 1e-9 {
                    return bad(
                        "loading.custom.basis",
                        format!("error {err:.1e}"),
                        "rows must be orthonormal in Mandel form",
                    );
                }
            }
        }
        let e = &self.engine;
        if !(0.0..1.0).contains(&e.damping) {
            return bad("engine.damping", e.damping.to_string(), "must be in [0, 1)");
        }
        if !(e.timestep_safety > 0.0 && e.timestep_safety <= 1.0) {
            return bad(
                "engine.timestep_safety",
                e.timestep_safety.to_string(),
                "must be in (0, 1]",
            );
        }
        if self.output.every == 0 {
            return bad("output.every", "0".into(), "must be at least 1");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<RunConfig, ConfigError> {
        RunConfig::parse(s, Path::new("test.toml"))
    }

    #[test]
    fn defaults_fill_everything_but_the_packing() {
        let c = parse("version = 1\n[packing]\nparticles = 500\n").unwrap();
        assert_eq!(c.model.interaction_ratio, 1.5);
        assert_eq!(c.loading.preset, Preset::UniaxialTension);
        assert_eq!(c.engine.damping, 0.8);
        assert!(c.output.vtk);
        assert_eq!(c.packing.particles, 500);
    }

    #[test]
    fn custom_paths_parse() {
        let c = parse(
            "version = 1\n[packing]\n[loading]\npreset = \"custom\"\n\
             [[loading.custom.components]]\nkind = \"strain\"\nknots = [[0, 0], [1, 1]]\n\
             [[loading.custom.components]]\nkind = \"stress\"\nknots = [[0, 0]]\n\
             [[loading.custom.components]]\nkind = \"stress\"\nknots = [[0, 0]]\n\
             [[loading.custom.components]]\nkind = \"stress\"\nknots = [[0, 0]]\n\
             [[loading.custom.components]]\nkind = \"stress\"\nknots = [[0, 0]]\n\
             [[loading.custom.components]]\nkind = \"stress\"\nknots = [[0, -1e6], [1e-3, -1e6]]\n",
        )
        .unwrap();
        assert_eq!(c.loading.custom.unwrap().components.len(), 6);
    }

    #[test]
    fn unknown_keys_and_bad_values_name_the_key() {
        let e = parse("version = 1\n[packing]\n[model]\nyoung = 3\n").unwrap_err();
        assert!(e.to_string().contains("young"), "{e}");
        let e = parse("version = 1\n[packing]\n[model]\nepsf = 1e-5\n").unwrap_err();
        assert!(e.to_string().contains("model.epsf"), "{e}");
        let e = parse("version = 2\n[packing]\n").unwrap_err();
        assert!(e.to_string().contains("version"), "{e}");
        let e = parse("version = 1\n[packing]\n[loading]\npreset = \"twist\"\n").unwrap_err();
        assert!(e.to_string().contains("twist"), "{e}");
        let e = parse("version = 1\n[packing]\n[engine]\ntimestep_safety = 3\n").unwrap_err();
        assert!(e.to_string().contains("engine.timestep_safety"), "{e}");
        let e = parse("version = 1\n[packing]\n[loading]\npreset = \"custom\"\n").unwrap_err();
        assert!(e.to_string().contains("loading.custom"), "{e}");
        let e = parse("version = 1\n").unwrap_err();
        assert!(e.to_string().contains("packing"), "{e}");
    }
}
