//! Validation of one `thrusters.<name>` block (mounting, limits, curve reference) and of one
//! `curves.<name>` block.

use std::collections::BTreeMap;

use super::docs;
use super::reader::Reader;
use super::{
    ConfigError, ThrusterConfig, MAX_DIRECTION_COMPONENT, MAX_EFFECTIVENESS, MAX_POSITION,
    MAX_THRUST, MIN_DIRECTION_NORM, WEIGHT_RANGE,
};
use crate::geometry::Mounting;
use crate::params::{fmt_num, ParamValue};
use crate::thruster::{Curve, CurveError};

/// The mounting keys of a `thrusters.<name>` block (any one form).
pub(super) const MOUNTING_KEYS: [&str; 7] = [
    "position",
    "direction",
    "alpha_deg",
    "distance",
    "phi_deg",
    "z",
    "effectiveness",
];

/// The key a thruster setting is read from: `thrusters.<name>.<field>` when the block gives
/// it, else `thruster_defaults.<field>` when that is given, else the block's key (whose
/// documented default, or absence, then applies).
fn pick(r: &Reader<'_>, name: &str, field: &str) -> String {
    let own = format!("thrusters.{name}.{field}");
    let default = format!("thruster_defaults.{field}");
    if !r.contains(&own) && r.contains(&default) {
        default
    } else {
        own
    }
}

/// One `thrusters.<name>` block, with `thruster_defaults.*` for the keys it does not give.
/// `mounting` is the URDF's, when there is one: then a mounting key in the block is an error.
pub(super) fn read_thruster(
    r: &mut Reader<'_>,
    name: &str,
    curves: &BTreeMap<String, Curve>,
    mounting: Option<(Mounting, &str)>,
) -> Result<ThrusterConfig, ConfigError> {
    let mounting = match mounting {
        None => read_mounting(r, name)?,
        Some((m, source)) => {
            if let Some(f) = MOUNTING_KEYS
                .iter()
                .find(|f| r.contains(&format!("thrusters.{name}.{f}")))
            {
                return Err(ConfigError::invalid(
                    format!("thrusters.{name}.{f}"),
                    "given",
                    format!("cannot be set with {source}: the URDF joint gives the mounting; remove the key"),
                ));
            }
            m
        }
    };
    let curve = read_curve_ref(r, name, curves)?;
    let envelope = match curve.as_ref().and_then(|c| curves.get(c)) {
        Some(Curve::Measured { curve, .. }) => Some(curve.envelope()),
        _ => None,
    };
    let (min_thrust, max_thrust) = read_limits(r, name, envelope)?;
    let weight = read_weight(r, name)?;
    let enabled = r.bool_or(&pick(r, name, "enabled"), &docs::ENABLED)?;
    let key = pick(r, name, "max_rate");
    let max_rate = r.f64_or(&key, &docs::MAX_RATE)?;
    if max_rate < 0.0 {
        return Err(ConfigError::invalid(
            key,
            format!("{} N/s", fmt_num(max_rate)),
            "must be >= 0 N/s (0 = no rate limit)",
        ));
    }
    Ok(ThrusterConfig {
        name: name.to_string(),
        mounting,
        min_thrust,
        max_thrust,
        weight,
        enabled,
        max_rate: (max_rate > 0.0).then_some(max_rate),
        curve,
    })
}

/// Exactly one of the three mounting forms.
fn read_mounting(r: &mut Reader<'_>, name: &str) -> Result<Mounting, ConfigError> {
    let k = |f: &str| format!("thrusters.{name}.{f}");
    let position = r.vec_n::<3>(&k("position"))?;
    let direction = r.vec_n::<3>(&k("direction"))?;
    let alpha = r.f64_opt(&k("alpha_deg"))?;
    let distance = r.f64_opt(&k("distance"))?;
    let phi = r.f64_opt(&k("phi_deg"))?;
    let z = r.f64_opt(&k("z"))?;
    let effectiveness = r.vec_n::<6>(&k("effectiveness"))?;

    let vector_given = position.is_some() || direction.is_some();
    let planar_given = alpha.is_some() || distance.is_some() || phi.is_some() || z.is_some();
    let forms = [vector_given, planar_given, effectiveness.is_some()]
        .iter()
        .filter(|&&b| b)
        .count();
    if forms > 1 {
        return Err(ConfigError::invalid(
            format!("thrusters.{name}"),
            "several mountings",
            "must give exactly one of: position + direction, alpha_deg + distance + phi_deg (+ z), or effectiveness",
        ));
    }
    if let Some(c) = effectiveness {
        if c.iter().any(|x| x.abs() > MAX_EFFECTIVENESS) {
            return Err(ConfigError::invalid(
                k("effectiveness"),
                ParamValue::DoubleArray(c.to_vec()),
                format!("has an entry beyond {MAX_EFFECTIVENESS} (N or N·m per N of thrust)"),
            ));
        }
        if c.iter().all(|x| *x == 0.0) {
            return Err(ConfigError::invalid(
                k("effectiveness"),
                ParamValue::DoubleArray(c.to_vec()),
                "is all zeros: the thruster would do nothing",
            ));
        }
        Ok(Mounting::Effectiveness(c))
    } else if planar_given {
        let need = |v: Option<f64>, f: &str| {
            v.ok_or_else(|| ConfigError::Missing {
                key: k(f),
                hint: "the planar form needs alpha_deg, distance and phi_deg".into(),
            })
        };
        let distance = need(distance, "distance")?;
        if distance > MAX_POSITION || z.is_some_and(|z| z.abs() > MAX_POSITION) {
            return Err(ConfigError::invalid(
                format!("thrusters.{name}"),
                format!("distance {distance} m, z {} m", z.unwrap_or(0.0)),
                format!("puts the thruster beyond {MAX_POSITION} m from the centre of gravity; distances are in metres"),
            ));
        }
        if distance < 0.0 {
            return Err(ConfigError::invalid(
                k("distance"),
                format!("{distance} m"),
                "must be >= 0 m",
            ));
        }
        Ok(Mounting::Planar {
            alpha_deg: need(alpha, "alpha_deg")?,
            distance,
            phi_deg: need(phi, "phi_deg")?,
            z: match z {
                Some(z) => z,
                None => r.f64_or(&k("z"), &docs::Z)?,
            },
        })
    } else {
        let position = position.ok_or_else(|| ConfigError::Missing {
            key: k("position"),
            hint: "give position [x, y, z] (m) and direction [x, y, z], or the planar alpha_deg/distance/phi_deg, or effectiveness".into(),
        })?;
        let d = direction.ok_or_else(|| ConfigError::Missing {
            key: k("direction"),
            hint: "the thrust axis [x, y, z] in the body frame".into(),
        })?;
        if position.iter().any(|x| x.abs() > MAX_POSITION) {
            return Err(ConfigError::invalid(
                k("position"),
                ParamValue::DoubleArray(position.to_vec()),
                format!("is beyond {MAX_POSITION} m from the centre of gravity; positions are in metres"),
            ));
        }
        if d.iter().any(|x| x.abs() > MAX_DIRECTION_COMPONENT) {
            return Err(ConfigError::invalid(
                k("direction"),
                ParamValue::DoubleArray(d.to_vec()),
                format!("has a component beyond {MAX_DIRECTION_COMPONENT:e}; give the axis as a (roughly) unit vector"),
            ));
        }
        let norm = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if norm < MIN_DIRECTION_NORM {
            return Err(ConfigError::invalid(
                k("direction"),
                ParamValue::DoubleArray(d.to_vec()),
                "has zero length: a thrust axis needs a direction",
            ));
        }
        Ok(Mounting::Vector {
            position,
            direction: d,
        })
    }
}

/// `(min_thrust, max_thrust)` in N: zero allowed, plausible, and in order. Each comes from the
/// thruster's block or `thruster_defaults`; an error names the key it came from. With a
/// measured curve (`envelope`: its widest limits over its voltages) both are optional and
/// default to the envelope; the limits in force at a voltage are the curve's there, narrowed
/// by these.
fn read_limits(
    r: &mut Reader<'_>,
    name: &str,
    envelope: Option<(f64, f64)>,
) -> Result<(f64, f64), ConfigError> {
    let min_key = pick(r, name, "min_thrust");
    let max_key = pick(r, name, "max_thrust");
    let (min_thrust, max_thrust) = match envelope {
        Some((lo, hi)) => (
            r.f64_opt(&min_key)?.unwrap_or(lo),
            r.f64_opt(&max_key)?.unwrap_or(hi),
        ),
        None => (
            r.f64_req(
                &min_key,
                "give it, or thruster_defaults.min_thrust: the most negative thrust in N (e.g. -40.0)",
            )?,
            r.f64_req(
                &max_key,
                "give it, or thruster_defaults.max_thrust: the largest positive thrust in N (e.g. 50.0)",
            )?,
        ),
    };
    if min_thrust > 0.0 {
        return Err(ConfigError::invalid(
            min_key,
            format!("{} N", fmt_num(min_thrust)),
            "must be <= 0 N: zero thrust must be allowed, it is the safe command",
        ));
    }
    if max_thrust < 0.0 {
        return Err(ConfigError::invalid(
            max_key,
            format!("{} N", fmt_num(max_thrust)),
            "must be >= 0 N: zero thrust must be allowed, it is the safe command",
        ));
    }
    if min_thrust < -MAX_THRUST || max_thrust > MAX_THRUST {
        let (key, v) = if max_thrust > MAX_THRUST {
            (max_key, max_thrust)
        } else {
            (min_key, min_thrust)
        };
        return Err(ConfigError::invalid(
            key,
            format!("{} N", fmt_num(v)),
            format!("is beyond {MAX_THRUST:e} N; thrust limits are in newtons"),
        ));
    }
    if max_thrust <= min_thrust {
        return Err(ConfigError::invalid(
            max_key,
            format!("{} N", fmt_num(max_thrust)),
            format!(
                "must be greater than min_thrust ({} N)",
                fmt_num(min_thrust)
            ),
        ));
    }
    Ok((min_thrust, max_thrust))
}

/// The weight, a diagonal entry of H.
fn read_weight(r: &mut Reader<'_>, name: &str) -> Result<f64, ConfigError> {
    let key = pick(r, name, "weight");
    let weight = r.f64_or(&key, &docs::WEIGHT)?;
    if weight > WEIGHT_RANGE.1 || (weight > 0.0 && weight < WEIGHT_RANGE.0) {
        return Err(ConfigError::invalid(
            key.clone(),
            fmt_num(weight),
            format!("must be in [{:e}, {:e}]: weights are relative, and beyond that range the solvers lose precision", WEIGHT_RANGE.0, WEIGHT_RANGE.1),
        ));
    }
    if weight <= 0.0 {
        return Err(ConfigError::invalid(
            key.clone(),
            fmt_num(weight),
            "must be greater than 0 (it is a diagonal entry of the positive definite H)",
        ));
    }
    Ok(weight)
}

/// The name of the thruster's curve, which must be defined; `None` for "" (no curve).
fn read_curve_ref(
    r: &mut Reader<'_>,
    name: &str,
    curves: &BTreeMap<String, Curve>,
) -> Result<Option<String>, ConfigError> {
    let key = pick(r, name, "curve");
    let curve = r.string_or(&key, &docs::CURVE)?;
    Ok(match curve.as_str() {
        "" => None,
        c => {
            if !curves.contains_key(c) {
                let have: Vec<&str> = curves.keys().map(|s| s.as_str()).collect();
                return Err(ConfigError::invalid(
                    key.clone(),
                    format!("\"{c}\""),
                    if have.is_empty() {
                        "names no curve: there is no curves.<name> block".to_string()
                    } else {
                        format!("names no curve; defined curves: {}", have.join(", "))
                    },
                ));
            }
            Some(curve.clone())
        }
    })
}

/// One `curves.<name>` block.
pub(super) fn read_curve(r: &mut Reader<'_>, name: &str) -> Result<Curve, ConfigError> {
    let k = |f: &str| format!("curves.{name}.{f}");
    let ty = r.str_opt(&k("type"))?.ok_or_else(|| ConfigError::Missing {
        key: k("type"),
        hint: "quadratic, table or measured".into(),
    })?;
    let unit = r.str_opt(&k("unit"))?.map(str::to_string);
    if ty == "measured" {
        if r.contains(&k("deadband")) {
            return Err(ConfigError::invalid(
                k("deadband"),
                "given",
                "does not apply to a measured curve: its dead band is the rows that give zero force; remove the key",
            ));
        }
        return super::measured_curve::read_measured(r, name, unit);
    }
    let deadband = r.f64_or(&k("deadband"), &docs::DEADBAND)?;
    let err = |e: CurveError| ConfigError::invalid(k(e.field), e.value, e.reason);
    match ty {
        "quadratic" => {
            let kf = r.f64_req(
                &k("k_forward"),
                "K in f = K n|n| for positive thrust, N/(rev/s)^2",
            )?;
            let kr = r.f64_req(
                &k("k_reverse"),
                "K in f = K n|n| for negative thrust, N/(rev/s)^2",
            )?;
            Curve::quadratic(kf, kr, deadband, unit).map_err(err)
        }
        "table" => {
            let thrust = r
                .doubles_opt(&k("thrust"))?
                .ok_or_else(|| ConfigError::Missing {
                    key: k("thrust"),
                    hint: "the table's thrust values in N, increasing".into(),
                })?;
            let command = r
                .doubles_opt(&k("command"))?
                .ok_or_else(|| ConfigError::Missing {
                    key: k("command"),
                    hint: "the command at each thrust value".into(),
                })?;
            Curve::table(thrust, command, deadband, unit).map_err(err)
        }
        other => Err(ConfigError::invalid(
            k("type"),
            format!("\"{other}\""),
            "is not a curve type; choose quadratic | table | measured",
        )),
    }
}
