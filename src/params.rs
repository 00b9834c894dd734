//! Literal ROS 2 parameters: the values a params file, `-p name:=value` or `ros2 param set`
//! provide, with flat dotted names (`thrusters.hfl.max_thrust`), before any validation.
//!
//! [`load_param_files`] reads params-file YAML with rcl's section matching; nested maps are
//! flattened to dotted names. Nothing here knows what a parameter means: that is
//! [`crate::config`]'s job.

use std::cell::Cell;
use std::collections::BTreeMap;
use std::fmt;
use std::io::Read;
use std::path::PathBuf;

use thiserror::Error;

/// A params file or parameter value that cannot be read as ROS parameters.
#[derive(Debug, Clone, Error, PartialEq)]
pub enum ParamsError {
    #[error("{file}: cannot read: {reason}", file = file.display())]
    Io { file: PathBuf, reason: String },
    #[error("invalid YAML: {reason}")]
    Yaml { reason: String },
    #[error("no parameters for node {node}: expected a top-level `{tried}` section with `ros__parameters`")]
    NoSection { node: String, tried: String },
    /// A value ROS parameters cannot hold (a nested list, mixed types, a null).
    #[error("{key} ({value}) {reason}")]
    Invalid {
        key: String,
        value: String,
        reason: String,
    },
    #[error("{file}: {inner}", file = file.display())]
    InFile {
        file: PathBuf,
        inner: Box<ParamsError>,
    },
}

/// One ROS 2 parameter value, with the types ROS parameters can have.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamValue {
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
    BoolArray(Vec<bool>),
    IntegerArray(Vec<i64>),
    DoubleArray(Vec<f64>),
    StringArray(Vec<String>),
}

impl ParamValue {
    /// The ROS type name, as `ros2 param describe` prints it.
    pub fn type_name(&self) -> &'static str {
        match self {
            ParamValue::Bool(_) => "bool",
            ParamValue::Integer(_) => "integer",
            ParamValue::Double(_) => "double",
            ParamValue::String(_) => "string",
            ParamValue::BoolArray(_) => "bool array",
            ParamValue::IntegerArray(_) => "integer array",
            ParamValue::DoubleArray(_) => "double array",
            ParamValue::StringArray(_) => "string array",
        }
    }

    /// Parses a `-p name:=value` value the way rcl does: as a YAML scalar or flow sequence.
    pub fn parse_cli(text: &str) -> Result<ParamValue, String> {
        let yaml = parse_yaml(text).map_err(|e| format!("`{text}` is not a valid value: {e}"))?;
        from_yaml_value(&yaml).map_err(|reason| format!("`{text}` {reason}"))
    }
}

impl fmt::Display for ParamValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fn list<T: fmt::Display>(f: &mut fmt::Formatter<'_>, v: &[T]) -> fmt::Result {
            write!(f, "[")?;
            for (i, x) in v.iter().enumerate() {
                if i > 0 {
                    write!(f, ", ")?;
                }
                write!(f, "{x}")?;
            }
            write!(f, "]")
        }
        match self {
            ParamValue::Bool(b) => write!(f, "{b}"),
            ParamValue::Integer(i) => write!(f, "{i}"),
            ParamValue::Double(d) => write!(f, "{}", fmt_num(*d)),
            ParamValue::String(s) => write!(f, "\"{s}\""),
            ParamValue::BoolArray(v) => list(f, v),
            ParamValue::IntegerArray(v) => list(f, v),
            ParamValue::DoubleArray(v) => {
                list(f, &v.iter().map(|x| fmt_num(*x)).collect::<Vec<_>>())
            }
            ParamValue::StringArray(v) => {
                let quoted: Vec<String> = v.iter().map(|s| format!("\"{s}\"")).collect();
                list(f, &quoted)
            }
        }
    }
}

/// Flat parameter names (`thrusters.hfl.max_thrust`) to values.
pub type ParamMap = BTreeMap<String, ParamValue>;

/// Largest params file read, in bytes (a shipped vehicle file is about 3 KB). A longer file,
/// or a device such as `/dev/zero`, is refused instead of being read without end.
pub const MAX_PARAMS_FILE_BYTES: usize = 4 * 1024 * 1024;

/// Most YAML values (scalars, lists and maps; keys included) one params file or `-p` value
/// may expand to, counting every expansion of an alias again. serde_yaml 0.9 bounds alias
/// jumps only by 100 x the document's events, which still lets a 28 KB file of aliases to a
/// large anchor expand to 1.6e7 values (gigabytes); this caps it before anything is built.
pub const MAX_YAML_VALUES: usize = 100_000;

/// Parses YAML text into a value, refusing documents that expand to more than
/// [`MAX_YAML_VALUES`] values (a "billion laughs" of anchors and aliases). The text is read
/// twice: once to count, once to build.
fn parse_yaml(text: &str) -> Result<serde_yaml::Value, serde_yaml::Error> {
    use serde::de::DeserializeSeed;
    let count = Cell::new(0usize);
    Budget(&count).deserialize(serde_yaml::Deserializer::from_str(text))?;
    serde_yaml::from_str(text)
}

/// Counts the values of a YAML document, failing past [`MAX_YAML_VALUES`]; builds nothing.
#[derive(Clone, Copy)]
struct Budget<'a>(&'a Cell<usize>);

impl Budget<'_> {
    fn take<E: serde::de::Error>(self) -> Result<(), E> {
        let n = self.0.get() + 1;
        self.0.set(n);
        if n > MAX_YAML_VALUES {
            return Err(E::custom(format!(
                "the document expands to more than {MAX_YAML_VALUES} values (MAX_YAML_VALUES; aliases of large anchors?)"
            )));
        }
        Ok(())
    }
}

impl<'de> serde::de::DeserializeSeed<'de> for Budget<'_> {
    type Value = ();
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> serde::de::Visitor<'de> for Budget<'_> {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("any YAML value")
    }
    fn visit_bool<E: serde::de::Error>(self, _: bool) -> Result<(), E> {
        self.take()
    }
    fn visit_i64<E: serde::de::Error>(self, _: i64) -> Result<(), E> {
        self.take()
    }
    fn visit_i128<E: serde::de::Error>(self, _: i128) -> Result<(), E> {
        self.take()
    }
    fn visit_u64<E: serde::de::Error>(self, _: u64) -> Result<(), E> {
        self.take()
    }
    fn visit_u128<E: serde::de::Error>(self, _: u128) -> Result<(), E> {
        self.take()
    }
    fn visit_f64<E: serde::de::Error>(self, _: f64) -> Result<(), E> {
        self.take()
    }
    fn visit_str<E: serde::de::Error>(self, _: &str) -> Result<(), E> {
        self.take()
    }
    fn visit_bytes<E: serde::de::Error>(self, _: &[u8]) -> Result<(), E> {
        self.take()
    }
    fn visit_unit<E: serde::de::Error>(self) -> Result<(), E> {
        self.take()
    }
    fn visit_none<E: serde::de::Error>(self) -> Result<(), E> {
        self.take()
    }
    fn visit_some<D: serde::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        self.take()?;
        serde::de::DeserializeSeed::deserialize(self, d)
    }
    fn visit_newtype_struct<D: serde::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        serde::de::DeserializeSeed::deserialize(self, d)
    }
    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        self.take()?;
        while seq.next_element_seed(self)?.is_some() {}
        Ok(())
    }
    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        self.take()?;
        while map.next_key_seed(self)?.is_some() {
            map.next_value_seed(self)?;
        }
        Ok(())
    }
    /// A tagged value (`!tag value`).
    fn visit_enum<A: serde::de::EnumAccess<'de>>(self, data: A) -> Result<(), A::Error> {
        use serde::de::VariantAccess;
        self.take()?;
        let (serde::de::IgnoredAny, variant) = data.variant()?;
        variant.newtype_variant_seed(self)
    }
}

fn from_yaml_value(v: &serde_yaml::Value) -> Result<ParamValue, String> {
    use serde_yaml::Value as Y;
    match v {
        Y::Bool(b) => Ok(ParamValue::Bool(*b)),
        Y::Number(n) => {
            if let Some(i) = n.as_i64() {
                Ok(ParamValue::Integer(i))
            } else if let Some(d) = n.as_f64() {
                Ok(ParamValue::Double(d))
            } else {
                Err("is a number out of range".into())
            }
        }
        Y::String(s) => Ok(ParamValue::String(s.clone())),
        Y::Sequence(items) => {
            if items.is_empty() {
                // rcl cannot type an empty list either; a string array is the useful guess
                // (`thruster_names: []`), and typed checks downstream report the rest.
                return Ok(ParamValue::StringArray(Vec::new()));
            }
            let scalars: Result<Vec<ParamValue>, String> = items
                .iter()
                .map(|item| match item {
                    Y::Sequence(_) | Y::Mapping(_) => Err(
                        "is a nested list or map inside a list, which ROS parameters cannot hold"
                            .to_string(),
                    ),
                    other => from_yaml_value(other),
                })
                .collect();
            let scalars = scalars?;
            if scalars.iter().all(|s| matches!(s, ParamValue::Bool(_))) {
                Ok(ParamValue::BoolArray(
                    scalars
                        .iter()
                        .map(|s| matches!(s, ParamValue::Bool(true)))
                        .collect(),
                ))
            } else if scalars.iter().all(|s| matches!(s, ParamValue::Integer(_))) {
                Ok(ParamValue::IntegerArray(
                    scalars
                        .iter()
                        .filter_map(|s| {
                            if let ParamValue::Integer(i) = s {
                                Some(*i)
                            } else {
                                None
                            }
                        })
                        .collect(),
                ))
            } else if scalars
                .iter()
                .all(|s| matches!(s, ParamValue::Integer(_) | ParamValue::Double(_)))
            {
                Ok(ParamValue::DoubleArray(
                    scalars
                        .iter()
                        .filter_map(|s| match s {
                            ParamValue::Integer(i) => Some(*i as f64),
                            ParamValue::Double(d) => Some(*d),
                            _ => None,
                        })
                        .collect(),
                ))
            } else if scalars.iter().all(|s| matches!(s, ParamValue::String(_))) {
                Ok(ParamValue::StringArray(
                    scalars
                        .iter()
                        .filter_map(|s| {
                            if let ParamValue::String(x) = s {
                                Some(x.clone())
                            } else {
                                None
                            }
                        })
                        .collect(),
                ))
            } else {
                Err("mixes types in one list, which ROS parameters cannot hold".into())
            }
        }
        Y::Null => Err("is empty (null)".into()),
        Y::Mapping(_) => Err("is a map, expected a value".into()),
        Y::Tagged(t) => from_yaml_value(&t.value),
    }
}

fn flatten(prefix: &str, v: &serde_yaml::Value, out: &mut ParamMap) -> Result<(), ParamsError> {
    match v {
        serde_yaml::Value::Mapping(map) => {
            for (k, child) in map {
                let key = match k {
                    serde_yaml::Value::String(s) => s.clone(),
                    serde_yaml::Value::Number(n) => n.to_string(),
                    serde_yaml::Value::Bool(b) => b.to_string(),
                    other => {
                        return Err(ParamsError::Invalid {
                            key: if prefix.is_empty() {
                                "ros__parameters".into()
                            } else {
                                prefix.to_string()
                            },
                            value: yaml_inline(other),
                            reason: "is used as a key, which must be a parameter name".into(),
                        })
                    }
                };
                let path = if prefix.is_empty() {
                    key
                } else {
                    format!("{prefix}.{key}")
                };
                flatten(&path, child, out)?;
            }
            Ok(())
        }
        other => {
            let value = from_yaml_value(other).map_err(|reason| ParamsError::Invalid {
                key: prefix.to_string(),
                value: yaml_inline(other),
                reason,
            })?;
            out.insert(prefix.to_string(), value);
            Ok(())
        }
    }
}

/// Longest value an error message shows, in characters; a longer one ends in `…`.
pub const MAX_SHOWN_VALUE: usize = 80;

/// A YAML value on one line for a message, shortened to [`MAX_SHOWN_VALUE`] characters
/// (a list of 10⁵ items is not printed, nor formatted).
fn yaml_inline(v: &serde_yaml::Value) -> String {
    let mut out = String::new();
    if inline_into(v, &mut out).is_err() {
        out = out.chars().take(MAX_SHOWN_VALUE).collect();
        out.push('…');
    }
    out
}

/// Appends `v` to `out`; `Err` once `out` is longer than [`MAX_SHOWN_VALUE`].
fn inline_into(v: &serde_yaml::Value, out: &mut String) -> Result<(), ()> {
    match v {
        serde_yaml::Value::Sequence(items) => {
            out.push('[');
            for (i, item) in items.iter().enumerate() {
                if i > 0 {
                    out.push_str(", ");
                }
                inline_into(item, out)?;
            }
            out.push(']');
        }
        serde_yaml::Value::Mapping(map) => {
            out.push('{');
            for (i, (k, x)) in map.iter().enumerate() {
                if i > 0 {
                    out.push_str(", ");
                }
                inline_into(k, out)?;
                out.push_str(": ");
                inline_into(x, out)?;
            }
            out.push('}');
        }
        serde_yaml::Value::Tagged(t) => {
            out.push_str(&format!("{} ", t.tag));
            inline_into(&t.value, out)?;
        }
        other => {
            let text = serde_yaml::to_string(other)
                .map(|s| s.trim().replace('\n', " "))
                .unwrap_or_else(|_| "?".into());
            out.push_str(&text);
        }
    }
    if out.chars().count() > MAX_SHOWN_VALUE {
        return Err(());
    }
    Ok(())
}

/// Normalises a node namespace to rcl's form: a leading `/`, no trailing one (`/` for root).
pub fn normalize_namespace(ns: &str) -> String {
    let trimmed = ns.trim_matches('/');
    if trimmed.is_empty() {
        "/".into()
    } else {
        format!("/{trimmed}")
    }
}

/// The fully qualified node name, `/ns/name`.
pub fn fully_qualified_name(node_name: &str, namespace: &str) -> String {
    let ns = normalize_namespace(namespace);
    if ns == "/" {
        format!("/{node_name}")
    } else {
        format!("{ns}/{node_name}")
    }
}

/// Reads the params-file sections that apply to the node, as rcl does: a top-level key that is
/// `/**`, the node name, or its fully qualified name (`/ns/name`, also without the leading `/`),
/// each holding `ros__parameters`. Sections apply in file order, so a later one overrides an
/// earlier one; a later file overrides an earlier file.
pub fn load_param_files(
    paths: &[PathBuf],
    node_name: &str,
    namespace: &str,
) -> Result<ParamMap, ParamsError> {
    let mut map = ParamMap::new();
    for path in paths {
        let io = |reason: String| ParamsError::Io {
            file: path.clone(),
            reason,
        };
        let file = std::fs::File::open(path).map_err(|e| io(e.to_string().to_lowercase()))?;
        let mut bytes = Vec::new();
        file.take(MAX_PARAMS_FILE_BYTES as u64 + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| io(e.to_string().to_lowercase()))?;
        if bytes.len() > MAX_PARAMS_FILE_BYTES {
            return Err(io(format!(
                "larger than the {} MiB cap for a params file (MAX_PARAMS_FILE_BYTES)",
                MAX_PARAMS_FILE_BYTES / (1024 * 1024)
            )));
        }
        let file_map =
            parse_params_bytes(&bytes, node_name, namespace).map_err(|e| ParamsError::InFile {
                file: path.to_path_buf(),
                inner: Box::new(e),
            })?;
        map.extend(resolve_paths(file_map, path));
    }
    Ok(map)
}

/// [`parse_params_yaml`] for a file's bytes, which must be UTF-8.
pub fn parse_params_bytes(
    bytes: &[u8],
    node_name: &str,
    namespace: &str,
) -> Result<ParamMap, ParamsError> {
    let text = std::str::from_utf8(bytes).map_err(|e| ParamsError::Yaml {
        reason: format!("not UTF-8 text ({e})"),
    })?;
    parse_params_yaml(text, node_name, namespace)
}

/// The parameters whose value is a file path. A relative path in a params file is resolved
/// against that file's directory (so a vehicle's params file can name the URDF beside it);
/// one given elsewhere (`-p`, the CLI) is relative to the working directory.
/// The measured tables' `curves.<curve>.tables.<table>.file` are paths too.
pub const PATH_PARAMETERS: &[&str] = &["urdf_file"];

/// Whether `key` names a file path (see [`PATH_PARAMETERS`]).
pub fn is_path_parameter(key: &str) -> bool {
    PATH_PARAMETERS.contains(&key)
        || (key.starts_with("curves.") && key.contains(".tables.") && key.ends_with(".file"))
}

fn resolve_paths(mut map: ParamMap, file: &std::path::Path) -> ParamMap {
    let dir = file.parent().unwrap_or(std::path::Path::new(""));
    for (key, value) in map.iter_mut() {
        if !is_path_parameter(key) {
            continue;
        }
        if let ParamValue::String(p) = value {
            if !p.is_empty() && std::path::Path::new(p.as_str()).is_relative() {
                *p = dir.join(p.as_str()).to_string_lossy().into_owned();
            }
        }
    }
    map
}

/// [`load_param_files`] for one file's text (tests, and `-p` free callers).
pub fn parse_params_yaml(
    text: &str,
    node_name: &str,
    namespace: &str,
) -> Result<ParamMap, ParamsError> {
    let doc = parse_yaml(text).map_err(|e| ParamsError::Yaml {
        reason: e.to_string(),
    })?;
    let top = match &doc {
        serde_yaml::Value::Mapping(m) => m,
        _ => {
            return Err(ParamsError::Yaml {
                reason: "a params file must be a map of node names to `ros__parameters`".into(),
            })
        }
    };
    let fq = fully_qualified_name(node_name, namespace);
    let accepted = [
        "/**".to_string(),
        node_name.to_string(),
        fq.clone(),
        fq.trim_start_matches('/').to_string(),
    ];
    let mut map = ParamMap::new();
    let mut matched = false;
    for (k, v) in top {
        let Some(key) = k.as_str() else { continue };
        if !accepted.iter().any(|a| a == key) {
            continue;
        }
        matched = true;
        let params = match v {
            serde_yaml::Value::Mapping(m) => m.get("ros__parameters"),
            _ => None,
        };
        let Some(params) = params.filter(|p| p.is_mapping()) else {
            return Err(ParamsError::Yaml {
                reason: format!(
                    "section `{key}` has no `ros__parameters` map (parameter names to values)"
                ),
            });
        };
        flatten("", params, &mut map)?;
    }
    if !matched {
        return Err(ParamsError::NoSection {
            node: fq,
            tried: accepted[..3].join("`, `"),
        });
    }
    Ok(map)
}

/// An error message on one line: the control characters a message echoes from its input
/// (a newline inside a `-p` value or a YAML string) written as escapes (`\n`, `\u{1b}`).
pub fn one_line(text: &str) -> String {
    if !text.chars().any(char::is_control) {
        return text.to_string();
    }
    text.chars()
        .map(|c| match c {
            '\n' => "\\n".to_string(),
            '\r' => "\\r".to_string(),
            '\t' => "\\t".to_string(),
            c if c.is_control() => c.escape_unicode().to_string(),
            c => c.to_string(),
        })
        .collect()
}

/// A number for a message: plain for everyday magnitudes, scientific beyond them.
pub fn fmt_num(x: f64) -> String {
    if x != 0.0 && !(1e-4..1e7).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}
