//! Configs from the command line: a file or standard input (`-`), changed
//! by `--set key=value` overrides (dotted keys, TOML values) before it is
//! checked, so an override is validated exactly like the same line in the
//! file. Errors of the file name its lines; errors of an override name its
//! key.

use crate::error::{shorten, ConfigError};
use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

/// One `--set key=value`.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// Dotted key, e.g. `model.eps0`.
    pub key: String,
    /// The value: TOML (`1e-4`, `true`, `"biaxial"`, `[0, 0, 1]`); a bare
    /// word that is not TOML is taken as a string (`preset=biaxial`).
    pub value: toml::Value,
}

impl std::str::FromStr for Override {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let (key, raw) = s
            .split_once('=')
            .ok_or_else(|| format!("`{s}`: give key=value, e.g. model.eps0=1e-4"))?;
        let key = key.trim();
        let ok_key = !key.is_empty()
            && key
                .split('.')
                .all(|p| !p.is_empty() && p.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'));
        if !ok_key {
            return Err(format!(
                "`{key}` is not a dotted config key (e.g. model.eps0, loading.preset)"
            ));
        }
        let raw = raw.trim();
        let value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
            Ok(mut t) => t.remove("v").expect("the key just parsed"),
            Err(_) if raw.parse::<f64>().is_ok_and(f64::is_infinite) => {
                return Err(format!(
                    "`{key}={raw}`: the number is out of range (finite values are below 1.8e308)"
                ))
            }
            Err(_)
                if raw
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c)) =>
            {
                toml::Value::String(raw.to_string())
            }
            Err(_) => {
                return Err(format!(
                    "`{key}={raw}`: the value is not TOML (quote text: {key}='\"…\"')"
                ))
            }
        };
        if !finite(&value) {
            return Err(format!(
                "`{key}={raw}`: not a finite number (nan and inf are no values of a config)"
            ));
        }
        Ok(Self {
            key: key.to_string(),
            value,
        })
    }
}

/// The first key of `table` holding a number that is not finite, and it.
fn non_finite(table: &toml::Table, prefix: &str) -> Option<(String, f64)> {
    fn first(v: &toml::Value, key: &str) -> Option<(String, f64)> {
        match v {
            toml::Value::Float(x) if !x.is_finite() => Some((key.to_string(), *x)),
            toml::Value::Array(a) => a.iter().find_map(|v| first(v, key)),
            toml::Value::Table(t) => non_finite(t, key),
            _ => None,
        }
    }
    table.iter().find_map(|(k, v)| {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        first(v, &key)
    })
}

/// Whether every number in `v` is finite.
fn finite(v: &toml::Value) -> bool {
    match v {
        toml::Value::Float(x) => x.is_finite(),
        toml::Value::Array(a) => a.iter().all(finite),
        toml::Value::Table(t) => t.values().all(finite),
        _ => true,
    }
}

/// The text of a config file, or of standard input for `-`, and the
/// folder its relative paths refer to. Standard input is read once per
/// process and kept: a study reads its config twice (the run config, then
/// the sweeps' `[executor]`), and a pipe cannot be read again.
pub fn read_source(path: &Path) -> Result<(String, PathBuf), ConfigError> {
    static STDIN: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    let read_err = |error| ConfigError::Read {
        path: path.to_path_buf(),
        error: Box::new(error),
    };
    let kind = pericell_io::InputKind::Config;
    if path == Path::new("-") {
        let text = match STDIN.get() {
            Some(t) => t.clone(),
            None => {
                let t = pericell_io::read_stdin_text(kind).map_err(read_err)?;
                STDIN.get_or_init(|| t).clone()
            }
        };
        return Ok((text, PathBuf::from(".")));
    }
    let text = pericell_io::read_input_text(path, kind).map_err(read_err)?;
    let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    Ok((text, base))
}

/// Sets `o` in `table`, creating the tables on its way.
fn set(table: &mut toml::Table, o: &Override) -> Result<(), String> {
    let parts: Vec<&str> = o.key.split('.').collect();
    let (last, path) = parts.split_last().expect("a checked key");
    let mut t = table;
    for (k, p) in path.iter().enumerate() {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry.as_table_mut().ok_or_else(|| {
            format!(
                "`{}` is not a table, so `{}` cannot be set",
                parts[..=k].join("."),
                o.key
            )
        })?;
    }
    t.insert(last.to_string(), o.value.clone());
    if parts.len() == 2 && parts[0] == "model" {
        for other in crate::model::alternatives(last) {
            t.remove(other);
        }
    }
    Ok(())
}

/// A relative `packing.file` given on the command line refers to the
/// working folder, where the user typed it.
fn from_here(o: &Override) -> Override {
    match (&o.value, o.key.as_str()) {
        (toml::Value::String(f), "packing.file") if Path::new(f).is_relative() => Override {
            key: o.key.clone(),
            value: toml::Value::String(
                std::env::current_dir()
                    .map(|d| d.join(f).to_string_lossy().into_owned())
                    .unwrap_or_else(|_| f.clone()),
            ),
        },
        _ => o.clone(),
    }
}

/// `value` (a serialized config) with `overrides` applied, as `T`; errors
/// name the keys.
pub fn override_value<T: DeserializeOwned>(
    value: toml::Value,
    overrides: &[Override],
) -> Result<T, String> {
    let toml::Value::Table(mut table) = value else {
        return Err("not a table".into());
    };
    for o in overrides {
        set(&mut table, &from_here(o))?;
    }
    toml::Value::Table(table)
        .try_into::<T>()
        .map_err(|e| e.to_string().replace('\n', " "))
}

/// `text` (labelled `path`) parsed as `T` with `overrides` applied: the
/// text alone first, so its errors carry its lines; then the overrides,
/// whose errors name their keys. Returns the table too (for checks of the
/// keys as written).
pub fn parse_with<T: DeserializeOwned>(
    text: &str,
    path: &Path,
    overrides: &[Override],
) -> Result<(T, toml::Table), ConfigError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut table: toml::Table = toml::from_str(text).map_err(|e| parse_error(path, &e))?;
    if let Some((key, v)) = non_finite(&table, "") {
        return Err(ConfigError::Value {
            path: path.to_path_buf(),
            key,
            value: v.to_string(),
            reason: "every number of a config must be finite (nan and inf are no values)".into(),
        });
    }
    if overrides.is_empty() {
        let v: T = toml::from_str(text).map_err(|e| parse_error(path, &e))?;
        return Ok((v, table));
    }
    toml::from_str::<T>(text).map_err(|e| parse_error(path, &e))?;
    let keys: Vec<&str> = overrides.iter().map(|o| o.key.as_str()).collect();
    let bad = |message: String| ConfigError::Parse {
        path: path.to_path_buf(),
        message: format!("--set {}: {message}", keys.join(", ")),
    };
    for o in overrides {
        set(&mut table, &from_here(o)).map_err(bad)?;
    }
    let v = toml::Value::Table(table.clone())
        .try_into::<T>()
        .map_err(|e| bad(e.to_string().replace('\n', " ")))?;
    Ok((v, table))
}

/// A TOML error on one line, long tokens cut.
pub(crate) fn parse_error(path: &Path, e: &toml::de::Error) -> ConfigError {
    let one_line = e.to_string().replace('\n', " ");
    let words: Vec<String> = one_line
        .split_whitespace()
        .map(|w| shorten(w, 60))
        .collect();
    ConfigError::Parse {
        path: path.to_path_buf(),
        message: shorten(&words.join(" "), 400),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_are_toml_or_bare_words() {
        let o: Override = "model.eps0=1.2e-4".parse().unwrap();
        assert_eq!(o.value, toml::Value::Float(1.2e-4));
        let o: Override = "loading.preset=biaxial".parse().unwrap();
        assert_eq!(o.value, toml::Value::String("biaxial".into()));
        let o: Override = "output.vtk=false".parse().unwrap();
        assert_eq!(o.value, toml::Value::Boolean(false));
        let o: Override = "loading.rotation_axis=[1, 0, 0]".parse().unwrap();
        assert!(o.value.is_array());
        assert!("model eps0=1".parse::<Override>().is_err());
        assert!("nokey".parse::<Override>().is_err());
        assert!("a.b=[1,".parse::<Override>().is_err());
    }

    #[test]
    fn overrides_set_nested_keys_and_report_their_errors() {
        let mut t = toml::Table::new();
        set(&mut t, &"a.b.c=1".parse().unwrap()).unwrap();
        assert_eq!(t["a"]["b"]["c"].as_integer(), Some(1));
        let e = set(&mut t, &"a.b.c.d=1".parse().unwrap()).unwrap_err();
        assert!(e.contains("`a.b.c` is not a table"), "{e}");
    }
}
