//! [`Reader`]: typed values out of a [`ParamMap`]. A missing key takes its documented default,
//! read exactly as a given value would be; every key read is remembered, so that the rest can
//! be reported as unknown.

use std::collections::BTreeSet;

use super::docs::ParamDoc;
use super::ConfigError;
use crate::params::{ParamMap, ParamValue};

/// Reads typed values out of a [`ParamMap`], remembering which keys were used so that the rest
/// can be reported as unknown.
pub(super) struct Reader<'a> {
    map: &'a ParamMap,
    used: BTreeSet<&'a str>,
}

fn wrong(key: &str, v: &ParamValue, expected: &'static str) -> ConfigError {
    ConfigError::WrongType {
        key: key.into(),
        value: v.to_string(),
        expected,
        got: v.type_name(),
    }
}

fn finite(key: &str, x: f64) -> Result<f64, ConfigError> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(ConfigError::invalid(key, x, "must be a finite number"))
    }
}

fn to_f64(key: &str, v: &ParamValue) -> Result<f64, ConfigError> {
    match v {
        ParamValue::Double(d) => finite(key, *d),
        ParamValue::Integer(i) => Ok(*i as f64),
        v => Err(wrong(key, v, "a number (double)")),
    }
}

fn to_bool(key: &str, v: &ParamValue) -> Result<bool, ConfigError> {
    match v {
        ParamValue::Bool(b) => Ok(*b),
        v => Err(wrong(key, v, "true or false (bool)")),
    }
}

fn to_i64(key: &str, v: &ParamValue) -> Result<i64, ConfigError> {
    match v {
        ParamValue::Integer(i) => Ok(*i),
        v => Err(wrong(key, v, "a whole number (integer)")),
    }
}

/// A list of integers; an empty list of any type (YAML `[]` cannot say which) is one too.
fn to_i64s(key: &str, v: &ParamValue) -> Result<Vec<i64>, ConfigError> {
    match v {
        ParamValue::IntegerArray(i) => Ok(i.clone()),
        ParamValue::StringArray(a) if a.is_empty() => Ok(Vec::new()),
        ParamValue::DoubleArray(a) if a.is_empty() => Ok(Vec::new()),
        ParamValue::BoolArray(a) if a.is_empty() => Ok(Vec::new()),
        v => Err(wrong(key, v, "a list of whole numbers (integer array)")),
    }
}

fn to_str<'v>(key: &str, v: &'v ParamValue) -> Result<&'v str, ConfigError> {
    match v {
        ParamValue::String(s) => Ok(s),
        v => Err(wrong(key, v, "a string")),
    }
}

fn to_strings<'v>(key: &str, v: &'v ParamValue) -> Result<&'v [String], ConfigError> {
    match v {
        ParamValue::StringArray(s) => Ok(s),
        v => Err(wrong(key, v, "a list of strings")),
    }
}

impl<'a> Reader<'a> {
    /// Whether `key` was read.
    pub(super) fn used(&self, key: &str) -> bool {
        self.used.contains(key)
    }

    /// Whether `key` is given (without reading it).
    pub(super) fn contains(&self, key: &str) -> bool {
        self.map.contains_key(key)
    }

    /// The given keys that start with `prefix` (without reading them).
    pub(super) fn keys_with_prefix(&self, prefix: &str) -> Vec<&'a str> {
        self.map
            .range(prefix.to_string()..)
            .map(|(k, _)| k.as_str())
            .take_while(|k| k.starts_with(prefix))
            .collect()
    }

    pub(super) fn new(map: &'a ParamMap) -> Reader<'a> {
        Reader {
            map,
            used: BTreeSet::new(),
        }
    }

    fn get(&mut self, key: &str) -> Option<&'a ParamValue> {
        let (k, v) = self.map.get_key_value(key)?;
        self.used.insert(k.as_str());
        Some(v)
    }

    /// The value of `key`, or its documented default; a key without a default is missing.
    fn value_or_default(&mut self, key: &str, doc: &ParamDoc) -> Result<ParamValue, ConfigError> {
        match self.get(key) {
            Some(v) => Ok(v.clone()),
            None => doc.default.value().ok_or_else(|| ConfigError::Missing {
                key: key.into(),
                hint: doc.description.into(),
            }),
        }
    }

    /// The documented default of `key` as a number, whatever the map holds.
    pub(super) fn f64_default(key: &str, doc: &ParamDoc) -> Result<f64, ConfigError> {
        let v = doc.default.value().ok_or_else(|| ConfigError::Missing {
            key: key.into(),
            hint: doc.description.into(),
        })?;
        to_f64(key, &v)
    }

    pub(super) fn f64_opt(&mut self, key: &str) -> Result<Option<f64>, ConfigError> {
        self.get(key).map(|v| to_f64(key, v)).transpose()
    }

    pub(super) fn f64_or(&mut self, key: &str, doc: &ParamDoc) -> Result<f64, ConfigError> {
        to_f64(key, &self.value_or_default(key, doc)?)
    }

    pub(super) fn f64_req(&mut self, key: &str, hint: &str) -> Result<f64, ConfigError> {
        self.f64_opt(key)?.ok_or_else(|| ConfigError::Missing {
            key: key.into(),
            hint: hint.into(),
        })
    }

    pub(super) fn i64_or(&mut self, key: &str, doc: &ParamDoc) -> Result<i64, ConfigError> {
        to_i64(key, &self.value_or_default(key, doc)?)
    }

    pub(super) fn i64s_or(&mut self, key: &str, doc: &ParamDoc) -> Result<Vec<i64>, ConfigError> {
        to_i64s(key, &self.value_or_default(key, doc)?)
    }

    pub(super) fn bool_or(&mut self, key: &str, doc: &ParamDoc) -> Result<bool, ConfigError> {
        to_bool(key, &self.value_or_default(key, doc)?)
    }

    pub(super) fn str_opt(&mut self, key: &str) -> Result<Option<&'a str>, ConfigError> {
        self.get(key).map(|v| to_str(key, v)).transpose()
    }

    pub(super) fn string_or(&mut self, key: &str, doc: &ParamDoc) -> Result<String, ConfigError> {
        to_str(key, &self.value_or_default(key, doc)?).map(str::to_string)
    }

    pub(super) fn strings_opt(&mut self, key: &str) -> Result<Option<&'a [String]>, ConfigError> {
        self.get(key).map(|v| to_strings(key, v)).transpose()
    }

    pub(super) fn strings_or(
        &mut self,
        key: &str,
        doc: &ParamDoc,
    ) -> Result<Vec<String>, ConfigError> {
        to_strings(key, &self.value_or_default(key, doc)?).map(<[String]>::to_vec)
    }

    pub(super) fn doubles_opt(&mut self, key: &str) -> Result<Option<Vec<f64>>, ConfigError> {
        match self.get(key) {
            None => Ok(None),
            Some(ParamValue::DoubleArray(d)) => {
                for x in d {
                    finite(key, *x)?;
                }
                Ok(Some(d.clone()))
            }
            Some(ParamValue::IntegerArray(i)) => Ok(Some(i.iter().map(|&x| x as f64).collect())),
            Some(v) => Err(wrong(key, v, "a list of numbers")),
        }
    }

    pub(super) fn vec_n<const N: usize>(
        &mut self,
        key: &str,
    ) -> Result<Option<[f64; N]>, ConfigError> {
        let Some(v) = self.doubles_opt(key)? else {
            return Ok(None);
        };
        let arr: [f64; N] = v.as_slice().try_into().map_err(|_| {
            ConfigError::invalid(
                key,
                ParamValue::DoubleArray(v.clone()),
                format!("must have {N} numbers, has {}", v.len()),
            )
        })?;
        Ok(Some(arr))
    }
}
