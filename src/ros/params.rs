//! The node's ROS parameters: the six `rcl_interfaces` services, answered from one
//! store (pure; the DDS servers live in [`super::node`]).
//!
//! ros2-client has a parameter server of its own, but it validates one parameter at
//! a time and describes every parameter as "(description missing)" and writable.
//! Here a set is checked by the core against the *whole* candidate map, exactly as a
//! params file is, and `describe` reports the core's description, unit and
//! read-only flag. An invalid set is refused with the core's reason and leaves the
//! running configuration untouched.
//!
//! Descriptors carry the core's bounds (`floating_point_range`, from `config::docs`) and
//! the default in the description; `additional_constraints` stays empty.
//!
//! Differences from rclcpp, on purpose:
//! * an integer given for a double parameter (`ros2 param set /n thrusters.a.max_thrust 60`)
//!   is converted to a double rather than refused (rclcpp refuses it): `ros2 param set`
//!   parses `60` as an integer, and refusing a whole number of newtons helps nobody; the
//!   value is validated, range included, as the double. An empty array takes the
//!   declared array type; every other type change is refused by the core's check;
//! * deleting (setting to NOT_SET) or declaring parameters is refused.

use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces::ListParametersResult;
use ros2_client::ParameterValue;

use crate::config::describe;
use crate::params::{ParamMap, ParamValue};

/// Converts a ROS parameter value to the core's type; `None` for NOT_SET and byte arrays.
pub fn from_ros(value: ParameterValue) -> Option<ParamValue> {
    Some(match value {
        ParameterValue::NotSet | ParameterValue::ByteArray(_) => return None,
        ParameterValue::Boolean(b) => ParamValue::Bool(b),
        ParameterValue::Integer(i) => ParamValue::Integer(i),
        ParameterValue::Double(d) => ParamValue::Double(d),
        ParameterValue::String(s) => ParamValue::String(s),
        ParameterValue::BooleanArray(v) => ParamValue::BoolArray(v),
        ParameterValue::IntegerArray(v) => ParamValue::IntegerArray(v),
        ParameterValue::DoubleArray(v) => ParamValue::DoubleArray(v),
        ParameterValue::StringArray(v) => ParamValue::StringArray(v),
    })
}

/// Converts a core value to a ROS parameter value.
pub fn to_ros(value: &ParamValue) -> ParameterValue {
    match value.clone() {
        ParamValue::Bool(b) => ParameterValue::Boolean(b),
        ParamValue::Integer(i) => ParameterValue::Integer(i),
        ParamValue::Double(d) => ParameterValue::Double(d),
        ParamValue::String(s) => ParameterValue::String(s),
        ParamValue::BoolArray(v) => ParameterValue::BooleanArray(v),
        ParamValue::IntegerArray(v) => ParameterValue::IntegerArray(v),
        ParamValue::DoubleArray(v) => ParameterValue::DoubleArray(v),
        ParamValue::StringArray(v) => ParameterValue::StringArray(v),
    }
}

/// `value` converted to the declared type where that loses nothing (integer → double,
/// empty array → declared array type); otherwise unchanged, for the core to judge.
pub fn coerce(declared: &ParamValue, value: ParamValue) -> ParamValue {
    use ParamValue as P;
    let empty = match &value {
        P::BoolArray(v) => v.is_empty(),
        P::IntegerArray(v) => v.is_empty(),
        P::DoubleArray(v) => v.is_empty(),
        P::StringArray(v) => v.is_empty(),
        _ => false,
    };
    match (declared, value) {
        (P::Double(_), P::Integer(i)) => P::Double(i as f64),
        (P::DoubleArray(_), P::IntegerArray(v)) => {
            P::DoubleArray(v.into_iter().map(|i| i as f64).collect())
        }
        (P::BoolArray(_), _) if empty => P::BoolArray(Vec::new()),
        (P::IntegerArray(_), _) if empty => P::IntegerArray(Vec::new()),
        (P::DoubleArray(_), _) if empty => P::DoubleArray(Vec::new()),
        (P::StringArray(_), _) if empty => P::StringArray(Vec::new()),
        (_, v) => v,
    }
}

fn ros_type_code(value: &ParamValue) -> u8 {
    use raw::ParameterType as T;
    match value {
        ParamValue::Bool(_) => T::BOOL,
        ParamValue::Integer(_) => T::INTEGER,
        ParamValue::Double(_) => T::DOUBLE,
        ParamValue::String(_) => T::STRING,
        ParamValue::BoolArray(_) => T::BOOL_ARRAY,
        ParamValue::IntegerArray(_) => T::INTEGER_ARRAY,
        ParamValue::DoubleArray(_) => T::DOUBLE_ARRAY,
        ParamValue::StringArray(_) => T::STRING_ARRAY,
    }
}

/// The parameter store behind the services.
#[derive(Clone, Debug)]
pub struct ParamStore {
    values: ParamMap,
}

/// The outcome of a set request.
#[derive(Debug)]
pub struct SetOutcome<T> {
    /// One result per requested parameter (one in total for an atomic set).
    pub results: Vec<Result<(), String>>,
    /// The validated configuration of the last accepted change, if any was accepted.
    pub accepted: Option<T>,
    /// Parameters whose value changed, with their new (coerced) values.
    pub changed: Vec<(String, ParamValue)>,
}

impl ParamStore {
    /// A store holding `values`, the running configuration with every default filled in.
    pub fn new(values: ParamMap) -> ParamStore {
        ParamStore { values }
    }

    /// The values held (what a new robot description is validated with, and what the tests
    /// inspect; the services answer through the methods below).
    pub fn values(&self) -> &ParamMap {
        &self.values
    }

    /// `list_parameters` with rclcpp's semantics: with no prefixes, names with fewer than
    /// `depth` separators (0 = any); otherwise names equal to a prefix or under `prefix.`
    /// within `depth` further levels. `prefixes` in the answer are the distinct
    /// namespaces (up to the last `.`) of the names listed.
    pub fn list(&self, prefixes: &[String], depth: u64) -> ListParametersResult {
        let within = |s: &str| depth == 0 || (s.matches('.').count() as u64) < depth;
        let mut result = ListParametersResult {
            names: Vec::new(),
            prefixes: Vec::new(),
        };
        for name in self.values.keys() {
            let listed = if prefixes.is_empty() {
                within(name)
            } else {
                prefixes.iter().any(|p| {
                    name == p
                        || name
                            .strip_prefix(p.as_str())
                            .is_some_and(|rest| rest.starts_with('.') && within(rest))
                })
            };
            if listed {
                result.names.push(name.clone());
                if let Some((ns, _)) = name.rsplit_once('.') {
                    if !result.prefixes.iter().any(|p| p == ns) {
                        result.prefixes.push(ns.to_string());
                    }
                }
            }
        }
        result
    }

    /// `get_parameters`: NOT_SET for unknown names.
    pub fn get(&self, names: &[String]) -> Vec<raw::ParameterValue> {
        names
            .iter()
            .map(|n| {
                // A thruster's inherited value (thruster_defaults) answers for it too.
                self.values
                    .get(n)
                    .or_else(|| self.inherited(n))
                    .map_or(ParameterValue::NotSet, to_ros)
                    .into()
            })
            .collect()
    }

    /// `get_parameter_types`: NOT_SET (0) for unknown names.
    pub fn types(&self, names: &[String]) -> Vec<u8> {
        names
            .iter()
            .map(|n| {
                self.values
                    .get(n)
                    .map_or(raw::ParameterType::NOT_SET, ros_type_code)
            })
            .collect()
    }

    /// `describe_parameters`, from the core's parameter documentation.
    pub fn describe(&self, names: &[String]) -> Vec<raw::ParameterDescriptor> {
        names
            .iter()
            .map(|name| {
                let (r#type, description, range, read_only) = match (self.values.get(name), describe(name)) {
                    (Some(value), Some(doc)) => {
                        let unit = if doc.unit.is_empty() {
                            String::new()
                        } else {
                            format!(" [{}]", doc.unit)
                        };
                        let ro = if doc.read_only {
                            " Read-only while the node runs: change it in the params file and restart."
                        } else {
                            ""
                        };
                        // A range is published for a number only.
                        let range = doc.range.filter(|_| matches!(value, ParamValue::Double(_) | ParamValue::Integer(_)));
                        (
                            ros_type_code(value),
                            format!("{}{unit}. Default: {}.{ro}", doc.description, doc.default),
                            range,
                            doc.read_only,
                        )
                    }
                    (Some(value), None) => (ros_type_code(value), String::new(), None, false),
                    (None, _) => (
                        raw::ParameterType::NOT_SET,
                        "unknown parameter".to_string(),
                        None,
                        true,
                    ),
                };
                // Which range a bounded number publishes follows its documented type (a double
                // given as a whole number in a waiting node's start-up map is still a double).
                let integer = describe(name).is_some_and(|d| d.ty == "integer");
                raw::ParameterDescriptor {
                    name: name.clone(),
                    r#type,
                    description,
                    additional_constraints: String::new(),
                    read_only,
                    dynamic_typing: false,
                    floating_point_range: range
                        .filter(|_| !integer)
                        .map(|r| raw::FloatingPointRange {
                            from_value: r.from,
                            to_value: r.to,
                            step: 0.0,
                        })
                        .into_iter()
                        .collect(),
                    integer_range: range
                        .filter(|_| integer)
                        .map(|r| raw::IntegerRange {
                            from_value: r.from as i64,
                            to_value: r.to as i64,
                            step: 1,
                        })
                        .into_iter()
                        .collect(),
                }
            })
            .collect()
    }

    /// For `thrusters.<name>.<key>` of a thruster that takes `<key>` from
    /// `thruster_defaults.<key>` (so the node declares no such parameter for it): that default's
    /// value, so that one thruster can be given its own value live (e.g. derated) like any
    /// other. `None` for any other name.
    fn inherited(&self, name: &str) -> Option<&ParamValue> {
        let rest = name.strip_prefix("thrusters.")?;
        let (thruster, key) = rest.split_once('.')?;
        let known = match self.values.get("thruster_names") {
            Some(ParamValue::StringArray(names)) => names.iter().any(|n| n == thruster),
            _ => false,
        };
        if !known {
            return None;
        }
        self.values.get(&format!("thruster_defaults.{key}"))
    }

    /// The candidate map after setting `name` to `value`, or why that is not allowed
    /// (unknown, read-only, deletion). The core's validation is not run here.
    fn candidate_change(
        &self,
        name: &str,
        value: ParameterValue,
        map: &mut ParamMap,
    ) -> Result<bool, String> {
        let Some(declared) = self.values.get(name).or_else(|| self.inherited(name)) else {
            return Err(format!(
                "parameter `{name}` is not declared by this node (`ros2 param list` shows the declared ones)"
            ));
        };
        let Some(value) = from_ros(value) else {
            return Err(format!(
                "parameter `{name}` cannot be deleted or set to a byte array (it is a {})",
                declared.type_name()
            ));
        };
        let value = coerce(declared, value);
        if let Some(doc) = describe(name) {
            if doc.read_only {
                if value == *declared {
                    return Ok(false);
                }
                use crate::config::docs::{CPU_AFFINITY, REALTIME_PRIORITY};
                let why = if name == REALTIME_PRIORITY.name || name == CPU_AFFINITY.name {
                    "it is applied to the node's threads when it starts"
                } else {
                    "it defines the allocator layout"
                };
                return Err(format!(
                    "parameter `{name}` is read-only while the node runs ({why}); \
                     change it in the params file and restart the node"
                ));
            }
        }
        let changed = map.get(name) != Some(&value);
        map.insert(name.to_string(), value);
        Ok(changed)
    }

    /// `set_parameters`: each parameter is applied on its own, in order, and each
    /// accepted one is validated together with the ones accepted before it.
    pub fn set_each<T, E: std::fmt::Display>(
        &mut self,
        params: Vec<(String, ParameterValue)>,
        mut validate: impl FnMut(&ParamMap) -> Result<T, E>,
    ) -> SetOutcome<T> {
        let mut outcome = SetOutcome {
            results: Vec::new(),
            accepted: None,
            changed: Vec::new(),
        };
        for (name, value) in params {
            let mut candidate = self.values.clone();
            let result = self
                .candidate_change(&name, value, &mut candidate)
                .and_then(|changed| {
                    let validated = validate(&candidate).map_err(|e| e.to_string())?;
                    if changed {
                        if let Some(v) = candidate.get(&name) {
                            outcome.changed.push((name.clone(), v.clone()));
                        }
                    }
                    self.values = candidate;
                    outcome.accepted = Some(validated);
                    Ok(())
                });
            outcome.results.push(result);
        }
        outcome
    }

    /// `set_parameters_atomically`: all or nothing, validated as one map.
    pub fn set_atomically<T, E: std::fmt::Display>(
        &mut self,
        params: Vec<(String, ParameterValue)>,
        validate: impl FnOnce(&ParamMap) -> Result<T, E>,
    ) -> SetOutcome<T> {
        let mut candidate = self.values.clone();
        let mut changed_names = Vec::new();
        let mut result = Ok(());
        for (name, value) in params {
            match self.candidate_change(&name, value, &mut candidate) {
                Ok(true) => changed_names.push(name),
                Ok(false) => {}
                Err(e) => {
                    result = Err(e);
                    break;
                }
            }
        }
        let mut outcome = SetOutcome {
            results: Vec::new(),
            accepted: None,
            changed: Vec::new(),
        };
        let result = result
            .and_then(|()| validate(&candidate).map_err(|e| e.to_string()))
            .map(|validated| {
                changed_names.dedup();
                outcome.changed = changed_names
                    .iter()
                    .filter_map(|n| candidate.get(n).map(|v| (n.clone(), v.clone())))
                    .collect();
                self.values = candidate;
                outcome.accepted = Some(validated);
            });
        outcome.results.push(result);
        outcome
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn store() -> ParamStore {
        let mut m = ParamMap::new();
        m.insert("method".into(), ParamValue::String("wls".into()));
        m.insert("wrench_timeout".into(), ParamValue::Double(0.5));
        m.insert(
            "thruster_names".into(),
            ParamValue::StringArray(vec!["a".into()]),
        );
        m.insert("thrusters.a.max_thrust".into(), ParamValue::Double(50.0));
        m.insert("thrusters.a.enabled".into(), ParamValue::Bool(true));
        m.insert(
            "thrusters.a.position".into(),
            ParamValue::DoubleArray(vec![0.0, 0.0, 0.0]),
        );
        m.insert("dof_priority.surge".into(), ParamValue::Double(1.0));
        ParamStore::new(m)
    }

    /// Stand-in for the core's check: method must be one of two names.
    fn check(map: &ParamMap) -> Result<String, String> {
        match map.get("method") {
            Some(ParamValue::String(m)) if m == "wls" || m == "qp" => Ok(m.clone()),
            Some(other) => Err(format!("method ({other}) is not a method")),
            None => Err("missing method".into()),
        }
    }

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn list_follows_rclcpp_depth_and_prefix_rules() {
        let s = store();
        let all = s.list(&[], 0);
        assert_eq!(all.names.len(), 7);
        assert_eq!(all.prefixes, names(&["dof_priority", "thrusters.a"]));
        assert_eq!(
            s.list(&[], 1).names,
            names(&["method", "thruster_names", "wrench_timeout"])
        );
        assert_eq!(
            s.list(&names(&["thrusters.a"]), 0).names,
            names(&[
                "thrusters.a.enabled",
                "thrusters.a.max_thrust",
                "thrusters.a.position"
            ])
        );
        // The separator after the prefix counts: `thrusters` + `.a.enabled` is 2 levels deep.
        assert!(s.list(&names(&["thrusters"]), 2).names.is_empty());
        assert_eq!(s.list(&names(&["thrusters"]), 3).names.len(), 3);
    }

    #[test]
    fn get_and_types_report_not_set_for_unknown_names() {
        let s = store();
        let got = s.get(&names(&["method", "nope"]));
        assert_eq!(got[0].ptype, raw::ParameterType::STRING);
        assert_eq!(got[0].string_value, "wls");
        assert_eq!(got[1].ptype, raw::ParameterType::NOT_SET);
        assert_eq!(
            s.types(&names(&["wrench_timeout", "nope"])),
            vec![raw::ParameterType::DOUBLE, raw::ParameterType::NOT_SET]
        );
    }

    #[test]
    fn describe_reports_core_docs_and_read_only_geometry() {
        let s = store();
        let d = s.describe(&names(&["wrench_timeout", "thrusters.a.position", "nope"]));
        assert!(!d[0].read_only);
        assert!(
            d[0].description.contains("watchdog") && d[0].description.contains("[s]"),
            "{}",
            d[0].description
        );
        assert!(d[1].read_only);
        assert!(
            d[1].description.contains("Read-only"),
            "{}",
            d[1].description
        );
        assert_eq!(d[1].r#type, raw::ParameterType::DOUBLE_ARRAY);
        assert_eq!(d[2].r#type, raw::ParameterType::NOT_SET);
        // The default is in the description; the bound in the range, from docs.rs.
        assert!(
            d[0].description.contains("Default: 0.5."),
            "{}",
            d[0].description
        );
        assert!(d[0].additional_constraints.is_empty());
        assert_eq!(d[0].floating_point_range.len(), 1);
        assert_eq!(d[0].floating_point_range[0].from_value, 0.0);
        assert!(d[1].floating_point_range.is_empty());
        let p = s.describe(&names(&["dof_priority.surge", "thrusters.a.max_thrust"]));
        let r = |i: usize| {
            (
                p[i].floating_point_range[0].from_value,
                p[i].floating_point_range[0].to_value,
            )
        };
        assert_eq!(r(0), (0.0, crate::config::MAX_DOF_PRIORITY));
        assert_eq!(r(1), (0.0, crate::config::MAX_THRUST));
    }

    #[test]
    fn accepted_set_changes_the_store_and_returns_the_validated_config() {
        let mut s = store();
        let out = s.set_each(
            vec![("method".into(), ParameterValue::String("qp".into()))],
            check,
        );
        assert_eq!(out.results, vec![Ok(())]);
        assert_eq!(out.accepted.as_deref(), Some("qp"));
        assert_eq!(
            out.changed,
            vec![("method".to_string(), ParamValue::String("qp".into()))]
        );
        assert_eq!(s.values()["method"], ParamValue::String("qp".into()));
    }

    #[test]
    fn refused_set_leaves_the_store_untouched_and_gives_the_reason() {
        let mut s = store();
        let out = s.set_each(
            vec![("method".into(), ParameterValue::String("nonsense".into()))],
            check,
        );
        assert_eq!(
            out.results,
            vec![Err("method (\"nonsense\") is not a method".to_string())]
        );
        assert!(out.accepted.is_none() && out.changed.is_empty());
        assert_eq!(s.values()["method"], ParamValue::String("wls".into()));
    }

    #[test]
    fn set_refuses_unknown_read_only_and_deletion() {
        let mut s = store();
        let out = s.set_each(
            vec![
                ("nope".into(), ParameterValue::Double(1.0)),
                (
                    "thrusters.a.position".into(),
                    ParameterValue::DoubleArray(vec![1.0, 0.0, 0.0]),
                ),
                ("method".into(), ParameterValue::NotSet),
                // Setting a read-only parameter to its current value is harmless.
                (
                    "thrusters.a.position".into(),
                    ParameterValue::DoubleArray(vec![0.0, 0.0, 0.0]),
                ),
            ],
            check,
        );
        let msgs: Vec<String> = out
            .results
            .iter()
            .map(|r| r.clone().err().unwrap_or_default())
            .collect();
        assert!(msgs[0].contains("not declared"), "{}", msgs[0]);
        assert!(msgs[1].contains("read-only"), "{}", msgs[1]);
        assert!(msgs[2].contains("cannot be deleted"), "{}", msgs[2]);
        assert_eq!(out.results[3], Ok(()));
        assert!(out.changed.is_empty());
    }

    #[test]
    fn set_each_applies_in_order_and_keeps_earlier_accepted_ones() {
        let mut s = store();
        let out = s.set_each(
            vec![
                ("wrench_timeout".into(), ParameterValue::Integer(2)),
                ("method".into(), ParameterValue::String("bad".into())),
            ],
            check,
        );
        assert!(out.results[0].is_ok() && out.results[1].is_err());
        assert_eq!(
            s.values()["wrench_timeout"],
            ParamValue::Double(2.0),
            "integer coerced to double"
        );
        assert_eq!(
            out.changed,
            vec![("wrench_timeout".to_string(), ParamValue::Double(2.0))]
        );
    }

    #[test]
    fn one_thruster_can_be_given_its_own_value_where_it_inherits_thruster_defaults() {
        let mut m = store().values().clone();
        m.insert(
            "thruster_defaults.min_thrust".into(),
            ParamValue::Double(-40.0),
        );
        let mut s = ParamStore::new(m);
        // Inherited: readable under the thruster's own name, and settable (as an integer too).
        let got = s.get(&names(&["thrusters.a.min_thrust"]));
        assert_eq!(
            ParameterValue::from(got[0].clone()),
            ParameterValue::Double(-40.0)
        );
        let out = s.set_each(
            vec![(
                "thrusters.a.min_thrust".into(),
                ParameterValue::Integer(-30),
            )],
            check,
        );
        assert!(out.results[0].is_ok(), "{:?}", out.results);
        assert_eq!(
            s.values()["thrusters.a.min_thrust"],
            ParamValue::Double(-30.0)
        );
        // Not for a thruster the node does not have, nor a key without a default.
        let out = s.set_each(
            vec![
                (
                    "thrusters.b.min_thrust".into(),
                    ParameterValue::Double(-30.0),
                ),
                ("thrusters.a.weight".into(), ParameterValue::Double(2.0)),
            ],
            check,
        );
        assert!(out.results.iter().all(|r| r.is_err()), "{:?}", out.results);
    }

    #[test]
    fn atomic_set_is_all_or_nothing() {
        let mut s = store();
        let out = s.set_atomically(
            vec![
                ("wrench_timeout".into(), ParameterValue::Double(1.0)),
                ("method".into(), ParameterValue::String("bad".into())),
            ],
            check,
        );
        assert!(out.results[0].is_err());
        assert_eq!(s.values()["wrench_timeout"], ParamValue::Double(0.5));
        let out = s.set_atomically(
            vec![
                ("wrench_timeout".into(), ParameterValue::Double(1.0)),
                ("method".into(), ParameterValue::String("qp".into())),
            ],
            check,
        );
        assert_eq!(out.results, vec![Ok(())]);
        assert_eq!(out.changed.len(), 2);
    }

    #[test]
    fn coerce_widens_integers_and_types_empty_arrays() {
        assert_eq!(
            coerce(&ParamValue::Double(0.0), ParamValue::Integer(3)),
            ParamValue::Double(3.0)
        );
        assert_eq!(
            coerce(
                &ParamValue::DoubleArray(vec![]),
                ParamValue::IntegerArray(vec![1])
            ),
            ParamValue::DoubleArray(vec![1.0])
        );
        assert_eq!(
            coerce(
                &ParamValue::DoubleArray(vec![1.0]),
                ParamValue::StringArray(vec![])
            ),
            ParamValue::DoubleArray(vec![])
        );
        assert_eq!(
            coerce(&ParamValue::String("a".into()), ParamValue::Integer(1)),
            ParamValue::Integer(1)
        );
    }
}
