//! Validation of a `curves.<name>` block of `type: measured`: its tables, each at one supply
//! voltage, read from a CSV file (`tables.<table>.file`) or given inline
//! (`tables.<table>.command`, `.force`, `.current`).

use std::collections::BTreeSet;

use super::reader::Reader;
use super::ConfigError;
use crate::params::fmt_num;
use crate::thruster::csv::{parse_rows, KGF};
use crate::thruster::{Curve, Measured, Rows, Table};

/// Largest CSV table read, bytes: a measured sheet is a few kB.
const MAX_TABLE_FILE_BYTES: u64 = 4 * 1024 * 1024;

/// Largest supply voltage accepted, V (a plausibility bound: a typo in mV is refused).
pub const MAX_SUPPLY_VOLTAGE: f64 = 1000.0;

pub(super) fn read_measured(
    r: &mut Reader<'_>,
    name: &str,
    unit: Option<String>,
) -> Result<Curve, ConfigError> {
    let k = |f: &str| format!("curves.{name}.{f}");
    let force_unit = r.str_opt(&k("force_unit"))?.unwrap_or("N").to_string();
    let inline_scale = match force_unit.as_str() {
        "N" => 1.0,
        "kgf" => KGF,
        other => {
            return Err(ConfigError::invalid(
                k("force_unit"),
                format!("\"{other}\""),
                "is not a force unit; choose N | kgf",
            ))
        }
    };
    let prefix = k("tables.");
    let labels: BTreeSet<&str> = r
        .keys_with_prefix(&prefix)
        .into_iter()
        .filter_map(|key| key[prefix.len()..].split_once('.').map(|(t, _)| t))
        .collect();
    if labels.is_empty() {
        return Err(ConfigError::Missing {
            key: k("tables"),
            hint: "a measured curve needs tables.<table>.voltage with a file (CSV) or inline command, force and current, one table per supply voltage".into(),
        });
    }
    let mut tables = Vec::new();
    let mut files = Vec::new();
    for label in labels {
        let t = |f: &str| format!("curves.{name}.tables.{label}.{f}");
        let voltage = r.f64_req(
            &t("voltage"),
            "the supply voltage the table was measured at, V",
        )?;
        if !(voltage > 0.0 && voltage <= MAX_SUPPLY_VOLTAGE) {
            return Err(ConfigError::invalid(
                t("voltage"),
                format!("{} V", fmt_num(voltage)),
                format!("must be in (0, {MAX_SUPPLY_VOLTAGE}] V"),
            ));
        }
        let file = r.str_opt(&t("file"))?.filter(|f| !f.is_empty());
        let inline = ["command", "force", "current"]
            .iter()
            .find(|f| r.contains(&t(f)))
            .copied();
        let (rows, source) = match (file, inline) {
            (Some(_), Some(f)) => {
                return Err(ConfigError::invalid(
                    t(f),
                    "given",
                    "cannot be set with file: give the rows in the file or inline, not both",
                ))
            }
            (Some(path), None) => (read_file(&t("file"), path)?, path.to_string()),
            (None, _) => {
                let mut col = |f: &str, hint: &str| {
                    r.doubles_opt(&t(f))?.ok_or_else(|| ConfigError::Missing {
                        key: t(f),
                        hint: format!("{hint} (or give file: a CSV with them)"),
                    })
                };
                let command = col("command", "the command of each row, e.g. pulse width in us")?;
                let force = col("force", "the thrust of each row, in force_unit")?;
                let current = col("current", "the current of each row, A")?;
                let force = force.iter().map(|f| f * inline_scale).collect();
                (
                    Rows {
                        command,
                        force,
                        current,
                    },
                    "inline".to_string(),
                )
            }
        };
        let table = Table::new(voltage, rows, source.clone()).map_err(|e| {
            let key = if file.is_some() {
                t("file")
            } else {
                t(e.field)
            };
            let value = if file.is_some() {
                format!("\"{source}\", {} {}", e.field, e.value)
            } else {
                e.value
            };
            ConfigError::invalid(key, value, e.reason)
        })?;
        tables.push(table);
        files.push((label.to_string(), file.map(str::to_string)));
    }
    // In voltage order, so that `files` follows the curve's tables (to_params).
    let mut order: Vec<usize> = (0..tables.len()).collect();
    order.sort_by(|&a, &b| tables[a].voltage.total_cmp(&tables[b].voltage));
    let files = order.iter().map(|&i| files[i].clone()).collect();
    let tables = order.iter().map(|&i| tables[i].clone()).collect();
    let measured =
        Measured::new(tables).map_err(|e| ConfigError::invalid(k("tables"), e.value, e.reason))?;
    Ok(Curve::measured(measured, unit, files))
}

/// The rows of a CSV table file; an error names the key, the path and the line.
fn read_file(key: &str, path: &str) -> Result<Rows, ConfigError> {
    let bad = |reason: String| ConfigError::invalid(key, format!("\"{path}\""), reason);
    let meta = std::fs::metadata(path).map_err(|e| {
        bad(format!(
            "cannot be read: {e} (a relative path is resolved against the directory of the params file that sets it: a copied params file needs the tables beside it, or absolute paths)"
        ))
    })?;
    if meta.len() > MAX_TABLE_FILE_BYTES {
        return Err(bad(format!(
            "is larger than the {} MiB cap for a table",
            MAX_TABLE_FILE_BYTES / (1024 * 1024)
        )));
    }
    let text = std::fs::read_to_string(path).map_err(|e| bad(format!("cannot be read: {e}")))?;
    parse_rows(&text).map_err(bad)
}
