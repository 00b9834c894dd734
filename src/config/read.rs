//! Validation of the top-level parameters: [`read_config`] checks every key, in short steps,
//! then reports whatever was not read as unknown.

use std::collections::{BTreeMap, BTreeSet};

use super::description::{read_source, read_urdf_vehicle};
use super::docs::{
    self, CURVE_PARAMETERS, PARAMETERS, THRUSTER_DEFAULT_PARAMETERS, THRUSTER_PARAMETERS,
};
use super::measured_curve::MAX_SUPPLY_VOLTAGE;
use super::reader::Reader;
use super::thrusters::{read_curve, read_thruster};
use super::{
    Config, ConfigError, DeadbandPolicy, DescriptionSource, Method, NodeSettings, SaturationPolicy,
    Scheduling, MAX_DOF_PRIORITY, MAX_THRUSTERS,
};
use crate::dof::Dof;
use crate::params::{fmt_num, ParamMap, ParamValue};
use crate::thruster::Curve;

/// Reads and validates every key of `map` into a [`Config`] (the controllability check is the
/// caller's, as it depends on the validation mode).
pub(super) fn read_config(
    map: &ParamMap,
    description: Option<&str>,
) -> Result<Config, ConfigError> {
    let mut r = Reader::new(map);
    let method = read_method(&mut r)?;
    let saturation = read_saturation(&mut r)?;
    let dofs = read_dofs(&mut r)?;
    let dof_priority = read_dof_priority(&mut r, &dofs)?;
    let svd_floor = r.f64_or("svd_floor", &docs::SVD_FLOOR)?;
    if !(0.0..1.0).contains(&svd_floor) {
        return Err(ConfigError::invalid(
            "svd_floor",
            svd_floor,
            "must be in [0, 1)",
        ));
    }
    let mut node = read_node_settings(&mut r)?;
    let supply_voltage = r.f64_or("supply_voltage", &docs::SUPPLY_VOLTAGE)?;
    if !(supply_voltage > 0.0 && supply_voltage <= MAX_SUPPLY_VOLTAGE) {
        return Err(ConfigError::invalid(
            "supply_voltage",
            format!("{} V", fmt_num(supply_voltage)),
            format!("must be in (0, {MAX_SUPPLY_VOLTAGE}] V"),
        ));
    }
    let max_current = r.f64_or("max_current", &docs::MAX_CURRENT)?;
    if max_current < 0.0 {
        return Err(ConfigError::invalid(
            "max_current",
            format!("{} A", fmt_num(max_current)),
            "must be >= 0 A (0 = no budget)",
        ));
    }
    let deadband = read_deadband(&mut r)?;
    // Curves first, so thrusters can refer to them.
    let curves = read_curves(&mut r, map)?;
    let thruster_defaults = read_thruster_defaults(&mut r, map)?;
    let mut thrusters = Vec::new();
    let urdf = match read_source(&mut r)? {
        None => {
            // Read (with their defaults) so that the keys are known; they apply to a URDF only.
            r.string_or("urdf.control_frame", &docs::URDF_CONTROL_FRAME)?;
            r.bool_or("urdf.use_gz_plugin", &docs::URDF_USE_GZ_PLUGIN)?;
            r.string_or("urdf.thruster_prefix", &docs::URDF_THRUSTER_PREFIX)?;
            let names = read_thruster_names(&mut r)?;
            for (i, name) in names.iter().enumerate() {
                check_thruster_name(name, &names[..i])?;
                thrusters.push(read_thruster(&mut r, name, &curves, None)?);
            }
            None
        }
        Some(source) => {
            let label = match source {
                DescriptionSource::File(_) => "urdf_file",
                DescriptionSource::Topic => "use_robot_description",
            };
            // With a URDF, body_frame defaults to urdf.control_frame; given, it must name it.
            let body_given = map.contains_key("body_frame");
            let (found, geometry) = read_urdf_vehicle(
                &mut r,
                map,
                source,
                description,
                body_given.then_some(node.body_frame.as_str()),
            )?;
            if !body_given {
                node.body_frame = geometry.control_frame.clone();
            }
            for t in found {
                thrusters.push(read_thruster(
                    &mut r,
                    &t.name,
                    &curves,
                    Some((t.mounting, label)),
                )?);
            }
            Some(geometry)
        }
    };
    // Anything not read is unknown: a typo must not be silently ignored.
    let known: Vec<&str> = thrusters.iter().map(|t| t.name.as_str()).collect();
    if let Some(key) = map.keys().find(|k| !r.used(k)) {
        return Err(unknown_key(key, &known));
    }
    if max_current > 0.0 {
        if let Some(t) = thrusters.iter().find(|t| {
            t.enabled
                && !matches!(
                    t.curve.as_ref().and_then(|c| curves.get(c)),
                    Some(Curve::Measured { .. })
                )
        }) {
            return Err(ConfigError::invalid(
                "max_current",
                format!("{} A", fmt_num(max_current)),
                format!("needs the current of every enabled thruster, and thruster {} has no measured curve (curves.<curve>.type: measured); set max_current: 0.0 or give it one", t.name),
            ));
        }
    }
    Ok(Config {
        method,
        dofs,
        saturation,
        supply_voltage,
        max_current,
        deadband,
        dof_priority,
        svd_floor,
        thrusters,
        curves,
        node,
        thruster_defaults,
        urdf,
    })
}

/// `thruster_defaults.<key>`: each known key given is type-checked here (and so is known);
/// its range is checked where a thruster takes it, naming this key.
fn read_thruster_defaults(r: &mut Reader<'_>, map: &ParamMap) -> Result<ParamMap, ConfigError> {
    let mut defaults = ParamMap::new();
    for doc in THRUSTER_DEFAULT_PARAMETERS {
        let key = format!("thruster_defaults.{}", doc.name);
        if !map.contains_key(&key) {
            continue;
        }
        let value = match doc.ty {
            "bool" => ParamValue::Bool(r.bool_or(&key, doc)?),
            "string" => ParamValue::String(r.string_or(&key, doc)?),
            _ => ParamValue::Double(r.f64_or(&key, doc)?),
        };
        defaults.insert(doc.name.to_string(), value);
    }
    Ok(defaults)
}

fn read_deadband(r: &mut Reader<'_>) -> Result<DeadbandPolicy, ConfigError> {
    let s = r.string_or("deadband", &docs::DEADBAND_POLICY)?;
    DeadbandPolicy::parse(&s).ok_or_else(|| {
        ConfigError::invalid(
            "deadband",
            format!("\"{s}\""),
            format!(
                "is not a dead-band policy; choose one of {}",
                DeadbandPolicy::choices()
            ),
        )
    })
}

fn read_method(r: &mut Reader<'_>) -> Result<Method, ConfigError> {
    let s = r.string_or("method", &docs::METHOD)?;
    Method::parse(&s).ok_or_else(|| {
        ConfigError::invalid(
            "method",
            format!("\"{s}\""),
            format!("is not a method; choose one of {}", Method::choices()),
        )
    })
}

fn read_saturation(r: &mut Reader<'_>) -> Result<SaturationPolicy, ConfigError> {
    let s = r.string_or("saturation", &docs::SATURATION)?;
    SaturationPolicy::parse(&s).ok_or_else(|| {
        ConfigError::invalid(
            "saturation",
            format!("\"{s}\""),
            format!(
                "is not a saturation policy; choose one of {}",
                SaturationPolicy::choices()
            ),
        )
    })
}

/// The controlled DOFs, in wrench order (sorted, unique).
fn read_dofs(r: &mut Reader<'_>) -> Result<Vec<Dof>, ConfigError> {
    let names = r.strings_or("dofs", &docs::DOFS)?;
    let listed = || ParamValue::StringArray(names.clone());
    let mut dofs = Vec::new();
    for n in &names {
        let d = Dof::parse(n).ok_or_else(|| {
            ConfigError::invalid(
                "dofs",
                listed(),
                format!(
                    "names `{n}`, which is not a DOF; use surge, sway, heave, roll, pitch, yaw"
                ),
            )
        })?;
        if dofs.contains(&d) {
            return Err(ConfigError::invalid(
                "dofs",
                listed(),
                format!("lists `{n}` twice"),
            ));
        }
        dofs.push(d);
    }
    if dofs.is_empty() {
        return Err(ConfigError::invalid(
            "dofs",
            "[]",
            "must list at least one DOF",
        ));
    }
    dofs.sort();
    Ok(dofs)
}

/// `dof_priority.<dof>`, indexed by [`Dof::index`]. A priority given for a DOF the vehicle
/// does not control is checked like the others but does not apply: it keeps the documented
/// default, and [`Config::to_params`] lists only the DOFs in `dofs`.
fn read_dof_priority(r: &mut Reader<'_>, dofs: &[Dof]) -> Result<[f64; 6], ConfigError> {
    let mut priority = [0.0; 6];
    for d in Dof::ALL {
        let key = format!("dof_priority.{d}");
        let p = r.f64_or(&key, &docs::DOF_PRIORITY)?;
        if !(p > 0.0 && p <= MAX_DOF_PRIORITY) {
            return Err(ConfigError::invalid(
                &key,
                p,
                format!("must be in (0, {MAX_DOF_PRIORITY:e}]"),
            ));
        }
        priority[d.index()] = if dofs.contains(&d) {
            p
        } else {
            Reader::f64_default(&key, &docs::DOF_PRIORITY)?
        };
    }
    Ok(priority)
}

fn read_node_settings(r: &mut Reader<'_>) -> Result<NodeSettings, ConfigError> {
    let body_frame = r.string_or("body_frame", &docs::BODY_FRAME)?;
    let wrench_timeout = r.f64_or("wrench_timeout", &docs::WRENCH_TIMEOUT)?;
    if wrench_timeout <= 0.0 {
        return Err(ConfigError::invalid(
            "wrench_timeout",
            format!("{} s", fmt_num(wrench_timeout)),
            "must be greater than 0 s",
        ));
    }
    let wrench_max_age = r.f64_or("wrench_max_age", &docs::WRENCH_MAX_AGE)?;
    if !(wrench_max_age > 0.0 && wrench_max_age <= wrench_timeout) {
        return Err(ConfigError::invalid(
            "wrench_max_age",
            format!("{} s", fmt_num(wrench_max_age)),
            format!(
                "must be greater than 0 s and at most wrench_timeout ({} s)",
                fmt_num(wrench_timeout)
            ),
        ));
    }
    let battery_timeout = r.f64_or("battery_timeout", &docs::BATTERY_TIMEOUT)?;
    if !(battery_timeout > 0.0) {
        return Err(ConfigError::invalid(
            "battery_timeout",
            format!("{} s", fmt_num(battery_timeout)),
            "must be greater than 0 s",
        ));
    }
    let voltage_filter = r.f64_or("voltage_filter", &docs::VOLTAGE_FILTER)?;
    if voltage_filter < 0.0 {
        return Err(ConfigError::invalid(
            "voltage_filter",
            format!("{} s", fmt_num(voltage_filter)),
            "must be >= 0 s (0 = unfiltered)",
        ));
    }
    Ok(NodeSettings {
        body_frame,
        wrench_timeout,
        wrench_max_age,
        battery_timeout,
        voltage_filter,
        publish_thruster_topics: r
            .bool_or("publish_thruster_topics", &docs::PUBLISH_THRUSTER_TOPICS)?,
        use_sim_time: r.bool_or("use_sim_time", &docs::USE_SIM_TIME)?,
        scheduling: read_scheduling(r)?,
    })
}

/// `realtime_priority` and `cpu_affinity`.
pub(super) fn read_scheduling(r: &mut Reader<'_>) -> Result<Scheduling, ConfigError> {
    let priority = r.i64_or("realtime_priority", &docs::REALTIME_PRIORITY)?;
    let realtime_priority = u8::try_from(priority)
        .ok()
        .filter(|&p| i64::from(p) <= docs::MAX_REALTIME_PRIORITY)
        .ok_or_else(|| {
            ConfigError::invalid(
                "realtime_priority",
                priority,
                format!(
                    "must be 0 (off) or a SCHED_FIFO priority from 1 to {}",
                    docs::MAX_REALTIME_PRIORITY
                ),
            )
        })?;
    let cpus = r.i64s_or("cpu_affinity", &docs::CPU_AFFINITY)?;
    let mut cpu_affinity = Vec::with_capacity(cpus.len());
    for cpu in cpus {
        let Some(c) = usize::try_from(cpu)
            .ok()
            .filter(|&c| (c as i64) < docs::MAX_CPUS)
        else {
            return Err(ConfigError::invalid(
                "cpu_affinity",
                cpu,
                format!(
                    "must be a CPU number from 0 to {} ([] = any CPU)",
                    docs::MAX_CPUS - 1
                ),
            ));
        };
        if !cpu_affinity.contains(&c) {
            cpu_affinity.push(c);
        }
    }
    Ok(Scheduling {
        realtime_priority,
        cpu_affinity,
    })
}

/// Every `curves.<name>` block of the map.
fn read_curves(r: &mut Reader<'_>, map: &ParamMap) -> Result<BTreeMap<String, Curve>, ConfigError> {
    let names: BTreeSet<&str> = map
        .keys()
        .filter_map(|k| k.strip_prefix("curves.")?.split_once('.').map(|(c, _)| c))
        .collect();
    let mut curves = BTreeMap::new();
    for c in names {
        curves.insert(c.to_string(), read_curve(r, c)?);
    }
    Ok(curves)
}

fn read_thruster_names<'a>(r: &mut Reader<'a>) -> Result<&'a [String], ConfigError> {
    let names = r.strings_opt("thruster_names")?.ok_or_else(|| ConfigError::Missing {
        key: "thruster_names".into(),
        hint: "list the thrusters in output order, e.g. thruster_names: [t1, t2, t3, t4], each with a thrusters.<name> block".into(),
    })?;
    if names.is_empty() {
        return Err(ConfigError::invalid(
            "thruster_names",
            "[]",
            "must name at least one thruster",
        ));
    }
    if names.len() > MAX_THRUSTERS {
        return Err(ConfigError::invalid(
            "thruster_names",
            format!("{} names", names.len()),
            format!("lists more than {MAX_THRUSTERS} thrusters"),
        ));
    }
    Ok(names)
}

/// A thruster name is a ROS name token, and unique (`earlier` are the names before it).
fn check_thruster_name(name: &str, earlier: &[String]) -> Result<(), ConfigError> {
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(ConfigError::invalid(
            "thruster_names",
            format!("\"{name}\""),
            "must be a ROS name: letters, digits and underscores",
        ));
    }
    if earlier.iter().any(|e| e == name) {
        return Err(ConfigError::invalid(
            "thruster_names",
            format!("\"{name}\""),
            "appears twice",
        ));
    }
    Ok(())
}

/// The error for a key nothing reads, listing the keys that are valid where it is.
fn unknown_key(key: &str, thrusters: &[&str]) -> ConfigError {
    if let Some(rest) = key.strip_prefix("thrusters.") {
        let name = rest.split_once('.').map_or(rest, |(name, _)| name);
        if !thrusters.contains(&name) {
            return ConfigError::Unknown {
                key: key.into(),
                valid: format!(
                    "thrusters.<name>.* for the names in thruster_names ({})",
                    thrusters.join(", ")
                ),
            };
        }
        let fields: Vec<&str> = THRUSTER_PARAMETERS.iter().map(|d| d.name).collect();
        return ConfigError::Unknown {
            key: key.into(),
            valid: format!("thrusters.{name}.{{{}}}", fields.join(", ")),
        };
    }
    if key.starts_with("thruster_defaults.") {
        let fields: Vec<&str> = THRUSTER_DEFAULT_PARAMETERS.iter().map(|d| d.name).collect();
        return ConfigError::Unknown {
            key: key.into(),
            valid: format!("thruster_defaults.{{{}}}", fields.join(", ")),
        };
    }
    if let Some(rest) = key.strip_prefix("curves.") {
        let name = rest.split('.').next().unwrap_or(rest);
        let fields: Vec<&str> = CURVE_PARAMETERS.iter().map(|d| d.name).collect();
        return ConfigError::Unknown {
            key: key.into(),
            valid: format!("curves.{name}.{{{}}}", fields.join(", ")),
        };
    }
    let mut valid: Vec<String> = PARAMETERS.iter().map(|d| d.name.to_string()).collect();
    valid.push("thrusters.<name>.*".into());
    valid.push("thruster_defaults.*".into());
    valid.push("curves.<curve>.*".into());
    ConfigError::Unknown {
        key: key.into(),
        valid: valid.join(", "),
    }
}
