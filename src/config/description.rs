//! A vehicle whose geometry comes from a robot description (`urdf_file` or
//! `use_robot_description`): which joints are thrusters, their names, and their mountings.
//! Limits and the rest still come from `thrusters.<name>` and `thruster_defaults`.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use super::docs;
use super::reader::Reader;
use super::{ConfigError, DescriptionSource, UrdfGeometry, MAX_POSITION, MAX_THRUSTERS};
use crate::geometry::Mounting;
use crate::params::{ParamMap, ParamValue};
use crate::urdf::{self, FoundBy, Selection, Urdf, UrdfError};

/// `urdf_file` and `use_robot_description`: where the geometry comes from (`None`: the
/// `thrusters.<name>` mountings). Both at once is an error.
pub(super) fn read_source(r: &mut Reader<'_>) -> Result<Option<DescriptionSource>, ConfigError> {
    let file = r.string_or("urdf_file", &docs::URDF_FILE)?;
    let topic = r.bool_or("use_robot_description", &docs::USE_ROBOT_DESCRIPTION)?;
    match (file.is_empty(), topic) {
        (false, true) => Err(ConfigError::invalid(
            "urdf_file",
            format!("\"{file}\""),
            "cannot be set with use_robot_description: true; take the geometry from one source, the file or the robot_description topic",
        )),
        (false, false) => Ok(Some(DescriptionSource::File(file))),
        (true, true) => Ok(Some(DescriptionSource::Topic)),
        (true, false) => Ok(None),
    }
}

impl DescriptionSource {
    /// The parameter an error about the description names, and its value.
    fn key_value(&self) -> (&'static str, String) {
        match self {
            DescriptionSource::File(path) => ("urdf_file", path.clone()),
            DescriptionSource::Topic => ("robot_description", "topic".into()),
        }
    }

    /// "urdf_file (path)" or "robot_description (topic)", for messages.
    fn label(&self) -> String {
        let (k, v) = self.key_value();
        format!("{k} ({v})")
    }

    fn error(&self, e: UrdfError) -> ConfigError {
        let (k, v) = self.key_value();
        ConfigError::invalid(k, v, e.0)
    }
}

/// One thruster of a URDF vehicle: its name, mounting (in the control frame) and joint.
pub(super) struct UrdfThruster {
    pub name: String,
    pub mounting: Mounting,
}

/// Reads the description, selects the thruster joints and computes their mountings.
/// `description` is the text when the caller has it (the topic's message; the file's text the
/// running node read at start-up); without it a file is read and the topic is waited for.
/// `body_frame`: the parameter, if given (then it must name the control frame).
pub(super) fn read_urdf_vehicle(
    r: &mut Reader<'_>,
    map: &ParamMap,
    source: DescriptionSource,
    description: Option<&str>,
    body_frame: Option<&str>,
) -> Result<(Vec<UrdfThruster>, UrdfGeometry), ConfigError> {
    let text: Arc<str> = match (&source, description) {
        (_, Some(text)) => Arc::from(text),
        (DescriptionSource::File(path), None) => {
            Arc::from(urdf::read_file(Path::new(path)).map_err(|e| source.error(e))?)
        }
        (DescriptionSource::Topic, None) => return Err(ConfigError::NoDescription),
    };
    let model = Urdf::parse(&text).map_err(|e| source.error(e))?;
    let control_frame = r.string_or("urdf.control_frame", &docs::URDF_CONTROL_FRAME)?;
    if !model.has_link(&control_frame) {
        let links: Vec<&str> = model.links().collect();
        return Err(ConfigError::invalid(
            "urdf.control_frame",
            format!("\"{control_frame}\""),
            format!(
                "is not a link of {} (links: {})",
                source.label(),
                urdf::list(&links)
            ),
        ));
    }
    if let Some(body_frame) = body_frame.filter(|&b| b != control_frame) {
        return Err(ConfigError::invalid(
            "body_frame",
            format!("\"{body_frame}\""),
            format!("must name urdf.control_frame (\"{control_frame}\"): the wrench is allocated about the control frame"),
        ));
    }
    let selection = Selection {
        use_gz_plugin: r.bool_or("urdf.use_gz_plugin", &docs::URDF_USE_GZ_PLUGIN)?,
        thruster_prefix: r.string_or("urdf.thruster_prefix", &docs::URDF_THRUSTER_PREFIX)?,
    };
    let names_given = r.strings_opt("thruster_names")?.map(<[String]>::to_vec);
    let joints: Vec<(String, FoundBy)> = match &names_given {
        Some(listed) => listed_joints(&model, listed, &source)?,
        None => model.select(&selection).map_err(|e| source.error(e))?,
    };
    if joints.len() > MAX_THRUSTERS {
        return Err(source.error(UrdfError(format!(
            "has {} thruster joints, more than {MAX_THRUSTERS}",
            joints.len()
        ))));
    }
    // Thruster names: each joint's ROS token, unique.
    let mut by_name: BTreeMap<String, &str> = BTreeMap::new();
    for (joint, _) in &joints {
        let name = urdf::thruster_name(joint);
        if name.starts_with(|c: char| c.is_ascii_digit()) || name.contains("__") {
            return Err(source.error(UrdfError(format!(
                "has thruster joint `{joint}`, whose thruster name `{name}` is not a ROS name token (it must not start with a digit or contain `__`, as `thrusters/<name>/cmd_thrust` and `thrusters.<name>.*` need); rename the joint"
            ))));
        }
        if let Some(other) = by_name.insert(name.clone(), joint) {
            return Err(source.error(UrdfError(format!(
                "has thruster joints `{other}` and `{joint}`, which both map to the thruster name `{name}`; rename one"
            ))));
        }
    }
    check_blocks(map, &model, &by_name, &source)?;
    let mut thrusters = Vec::with_capacity(joints.len());
    for (joint, _) in &joints {
        let (position, direction) = model
            .thruster_axis(joint, &control_frame)
            .map_err(|e| source.error(e))?;
        // A position that overflowed to inf or NaN (huge origins) is refused too.
        if position
            .iter()
            .any(|x| !x.is_finite() || x.abs() > MAX_POSITION)
        {
            return Err(source.error(UrdfError(format!(
                "puts joint `{joint}` beyond {MAX_POSITION} m from urdf.control_frame `{control_frame}`"
            ))));
        }
        thrusters.push(UrdfThruster {
            name: urdf::thruster_name(joint),
            mounting: Mounting::Vector {
                position,
                direction,
            },
        });
    }
    Ok((
        thrusters,
        UrdfGeometry {
            source,
            control_frame,
            selection,
            names_given,
            joints,
            text,
        },
    ))
}

/// `thruster_names` with a URDF: each entry a joint name, or a joint's thruster name.
fn listed_joints(
    model: &Urdf,
    listed: &[String],
    source: &DescriptionSource,
) -> Result<Vec<(String, FoundBy)>, ConfigError> {
    if listed.is_empty() {
        return Err(ConfigError::invalid(
            "thruster_names",
            "[]",
            "must name at least one thruster joint (or leave it out: the urdf.* rules then choose)",
        ));
    }
    let mut joints = Vec::new();
    for entry in listed {
        let joint = model
            .joints()
            .iter()
            .find(|j| j.name == *entry)
            .or_else(|| {
                model
                    .joints()
                    .iter()
                    .find(|j| urdf::thruster_name(&j.name) == *entry)
            })
            .ok_or_else(|| {
                ConfigError::invalid(
                    "thruster_names",
                    format!("\"{entry}\""),
                    format!(
                        "is not a joint of {}; the joints are: {}",
                        source.label(),
                        urdf::list(&model.joint_names())
                    ),
                )
            })?;
        if joints.iter().any(|(j, _)| *j == joint.name) {
            return Err(ConfigError::invalid(
                "thruster_names",
                format!("\"{entry}\""),
                "appears twice",
            ));
        }
        joints.push((joint.name.clone(), FoundBy::Listed));
    }
    Ok(joints)
}

/// Every `thrusters.<name>.*` key must be for a thruster joint of the description.
fn check_blocks(
    map: &ParamMap,
    model: &Urdf,
    thrusters: &BTreeMap<String, &str>,
    source: &DescriptionSource,
) -> Result<(), ConfigError> {
    let names: Vec<&str> = thrusters.keys().map(String::as_str).collect();
    for key in map.keys() {
        let Some(rest) = key.strip_prefix("thrusters.") else {
            continue;
        };
        let name = rest.split_once('.').map_or(rest, |(n, _)| n);
        if thrusters.contains_key(name) {
            continue;
        }
        let is_joint = model
            .joints()
            .iter()
            .any(|j| urdf::thruster_name(&j.name) == name);
        let why = if is_joint {
            format!("joint `{name}` is not a thruster by the urdf.* rules; list it in thruster_names to use it")
        } else {
            format!("{} has no joint `{name}`", source.label())
        };
        return Err(ConfigError::Unknown {
            key: key.clone(),
            valid: format!(
                "thrusters.<name>.* for the thrusters of the URDF ({}): {why}",
                names.join(", ")
            ),
        });
    }
    Ok(())
}

/// The parameters of a URDF vehicle's description (what [`super::Config::to_params`] emits for
/// it instead of the mountings).
pub(super) fn description_params(u: &UrdfGeometry, m: &mut ParamMap) {
    use ParamValue as P;
    match &u.source {
        DescriptionSource::File(path) => {
            m.insert("urdf_file".into(), P::String(path.clone()));
        }
        DescriptionSource::Topic => {
            m.insert("use_robot_description".into(), P::Bool(true));
        }
    }
    m.insert(
        "urdf.control_frame".into(),
        P::String(u.control_frame.clone()),
    );
    m.insert(
        "urdf.use_gz_plugin".into(),
        P::Bool(u.selection.use_gz_plugin),
    );
    m.insert(
        "urdf.thruster_prefix".into(),
        P::String(u.selection.thruster_prefix.clone()),
    );
    match &u.names_given {
        Some(names) => {
            m.insert("thruster_names".into(), P::StringArray(names.clone()));
        }
        None => {
            m.remove("thruster_names");
        }
    }
}
