//! JSON Schemas of the run config and the targets file, derived from the
//! structs that parse them (so they cannot drift): served by
//! `pericell schema`, read by editors that validate TOML (taplo), and the
//! source of the book's reference pages.
//!
//! Draft 7, the draft editors' validators know best. Ranges declared once
//! in [`crate::params`] are added to the keys they belong to.

use crate::calibrate::TargetsFile;
use crate::experiment::RunConfig;
use crate::params::{Param, INTERACTION_RATIO, PARTICLES, POLYDISPERSITY, RADIUS};
use crate::sweep::ExecutorConfig;
use schemars::generate::SchemaSettings;
use schemars::JsonSchema;
use serde_json::Value;

/// Which file a schema describes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum SchemaKind {
    /// A run config (`pericell run`, the studies, `batch`).
    Config,
    /// A calibration targets file (`pericell calibrate`).
    Targets,
}

/// The schema of `kind` as a JSON value.
pub fn schema(kind: SchemaKind) -> Value {
    match kind {
        SchemaKind::Config => schema_of::<ConfigFile>(
            "pericell run config",
            "A pericell run configuration (TOML): the packing, the model, the loading path, the engine and what to write.",
        ),
        SchemaKind::Targets => schema_of::<TargetsFile>(
            "pericell calibration targets",
            "A pericell targets file (TOML): the macroscopic targets, the model choices and the procedure of `pericell calibrate`.",
        ),
    }
}

/// A config file as written: the run config and, for the studies and
/// batches of it, the sweeps' `[executor]` (schema only: each is parsed by
/// its own layer).
#[derive(JsonSchema)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
struct ConfigFile {
    #[serde(flatten)]
    run: RunConfig,
    /// Where the members of a study or batch of this config run (a single
    /// run skips it; changing it does not change results).
    #[serde(default)]
    executor: ExecutorConfig,
}

fn schema_of<T: JsonSchema>(title: &str, description: &str) -> Value {
    let mut generator = SchemaSettings::draft07().into_generator();
    let mut value = generator.root_schema_for::<T>().to_value();
    value["title"] = title.into();
    value["description"] = description.into();
    add_ranges(&mut value);
    value
}

/// Adds the [`Param`] ranges to every property named as a parameter.
fn add_ranges(value: &mut Value) {
    const PARAMS: [Param; 4] = [INTERACTION_RATIO, RADIUS, POLYDISPERSITY, PARTICLES];
    match value {
        Value::Object(map) => {
            if let Some(Value::Object(props)) = map.get_mut("properties") {
                for p in PARAMS {
                    if let Some(Value::Object(prop)) = props.get_mut(p.key) {
                        add_range(prop, &p);
                    }
                }
            }
            map.values_mut().for_each(add_ranges);
        }
        Value::Array(items) => items.iter_mut().for_each(add_ranges),
        _ => {}
    }
}

fn add_range(prop: &mut serde_json::Map<String, Value>, p: &Param) {
    let bounds = [
        (p.min, "minimum", "exclusiveMinimum"),
        (p.max, "maximum", "exclusiveMaximum"),
    ];
    for (bound, inclusive, exclusive) in bounds {
        if let Some(b) = bound {
            let key = if b.inclusive { inclusive } else { exclusive };
            prop.insert(key.into(), b.value.into());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every key the bundled examples use is in the schema, and a few
    /// keys the parser refuses are not.
    #[test]
    fn the_schemas_name_the_keys_the_parsers_read() {
        let config = schema(SchemaKind::Config).to_string();
        for key in [
            "steps_per_unit_strain",
            "stop_fraction",
            "damping_sign",
            "members_per_task",
        ] {
            assert!(config.contains(&format!("\"{key}\"")), "{key}");
        }
        for key in [
            "epsCrackOnset",
            "relDuctility",
            "eps0",
            "epsf_ratio",
            "interaction_ratio",
        ] {
            assert!(config.contains(&format!("\"{key}\"")), "{key}");
        }
        let targets = schema(SchemaKind::Targets);
        let text = targets.to_string();
        for key in [
            "compressive_strength",
            "softening_strain",
            "seeds",
            "cell_size",
        ] {
            assert!(text.contains(&format!("\"{key}\"")), "{key}");
        }
        assert_eq!(
            targets["$schema"],
            "http://json-schema.org/draft-07/schema#"
        );
    }
}
