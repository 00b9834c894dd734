//! The robot description (URDF): which joints are thrusters, and where each one pushes.
//!
//! Read with `roxmltree` (one XML reader for the `<link>`/`<joint>` tree and for the
//! `<gazebo><plugin>` blocks a URDF model crate skips). Plain URDF only: a `.xacro` file is
//! refused with the command that expands it.
//!
//! **Which joints are thrusters** follows thruster_manager's rules, so the same URDFs work
//! unchanged ([`Selection`]): every `<joint_name>` of a `<gazebo><plugin>` whose `name` contains
//! `systems::Thruster` (`gz::sim::systems::Thruster`, `ignition::gazebo::systems::Thruster`), and
//! every joint whose name starts with a prefix; the union, sorted by joint name. An explicit
//! list replaces the rules.
//!
//! **Geometry.** With every joint at zero, forward kinematics from the control frame (a link)
//! to the joint gives its rotation R and origin p; the column of T is `[R·a; p × (R·a)]` with a
//! the joint's unit axis: positive thrust pushes along +axis, moments are about the control
//! frame's origin. URDF `rpy` is fixed-axis roll, pitch, yaw: R = Rz(y)·Ry(p)·Rx(r).

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::io::Read;
use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// Largest robot description read, in bytes (a file or a `robot_description` message).
pub const MAX_URDF_BYTES: usize = 4 * 1024 * 1024;

/// Most joints between a link and its root (real vehicles have a handful). A deeper chain
/// is refused: each thruster walks its chain, and tens of thousands of joints fit in
/// [`MAX_URDF_BYTES`], which would stall the node's loop for seconds per description.
pub const MAX_CHAIN_DEPTH: usize = 1000;

/// Joint axes shorter than this are refused as zero.
pub const MIN_AXIS_NORM: f64 = 1e-9;

/// Substring of a `<gazebo><plugin name="…">` that marks a thruster plugin (gz-sim and
/// ignition spellings both contain it).
pub const THRUSTER_PLUGIN: &str = "systems::Thruster";

/// Why a robot description cannot be used; the text names the element or joint.
#[derive(Clone, Debug, PartialEq)]
pub struct UrdfError(pub String);

impl fmt::Display for UrdfError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UrdfError {}

fn err<T>(text: impl Into<String>) -> Result<T, UrdfError> {
    Err(UrdfError(text.into()))
}

/// One `<joint>`, as written.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    pub name: String,
    /// `type` attribute (`continuous`, `fixed`, `revolute`, …).
    pub kind: String,
    pub parent: String,
    pub child: String,
    /// `<origin xyz>`, m.
    pub xyz: [f64; 3],
    /// `<origin rpy>`, rad.
    pub rpy: [f64; 3],
    /// `<axis xyz>` as written; `[1, 0, 0]`, the URDF default, without `<axis>`.
    pub axis: [f64; 3],
}

/// Which rule found a thruster joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FoundBy {
    /// A `<gazebo>` Thruster plugin's `<joint_name>`.
    Plugin,
    /// The thruster prefix.
    Prefix,
    /// Both rules.
    Both,
    /// Listed in `thruster_names`.
    Listed,
}

impl FoundBy {
    pub fn as_str(self) -> &'static str {
        match self {
            FoundBy::Plugin => "gz plugin",
            FoundBy::Prefix => "prefix",
            FoundBy::Both => "gz plugin, prefix",
            FoundBy::Listed => "thruster_names",
        }
    }
}

/// thruster_manager's selection rules.
#[derive(Clone, Debug, PartialEq)]
pub struct Selection {
    /// Joints named by `<gazebo>` Thruster plugins.
    pub use_gz_plugin: bool,
    /// Joints whose name starts with this; "" = this rule is off.
    pub thruster_prefix: String,
}

/// A parsed robot description: the kinematic tree and the thruster plugins' joints.
#[derive(Clone, Debug, PartialEq)]
pub struct Urdf {
    /// `<robot name>`.
    pub name: String,
    links: BTreeSet<String>,
    /// Document order.
    joints: Vec<Joint>,
    /// Child link → index of the joint that attaches it.
    parent_joint: BTreeMap<String, usize>,
    /// `<joint_name>`s of the thruster plugins, document order.
    plugin_joints: Vec<String>,
}

/// Reads a URDF file, refusing one over [`MAX_URDF_BYTES`] and `.xacro` files.
pub fn read_file(path: &Path) -> Result<String, UrdfError> {
    let name = path.to_string_lossy();
    if name.ends_with(".xacro") {
        return err(format!(
            "is a xacro file; this node reads plain URDF: expand it first, e.g. `xacro {name} > robot.urdf` (or `ros2 run xacro xacro {name} -o robot.urdf`)"
        ));
    }
    let file = std::fs::File::open(path)
        .map_err(|e| UrdfError(format!("cannot be read: {}", e.to_string().to_lowercase())))?;
    let mut bytes = Vec::new();
    file.take(MAX_URDF_BYTES as u64 + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| UrdfError(format!("cannot be read: {}", e.to_string().to_lowercase())))?;
    check_size(bytes.len())?;
    String::from_utf8(bytes).map_err(|e| UrdfError(format!("is not UTF-8 text: {e}")))
}

/// Refuses a description over [`MAX_URDF_BYTES`].
pub fn check_size(len: usize) -> Result<(), UrdfError> {
    if len > MAX_URDF_BYTES {
        return err(format!(
            "is larger than the {} MiB cap for a robot description (MAX_URDF_BYTES)",
            MAX_URDF_BYTES / (1024 * 1024)
        ));
    }
    Ok(())
}

/// Three numbers from an attribute such as `xyz="0 0 1"`.
fn triple(text: Option<&str>, what: &str, default: [f64; 3]) -> Result<[f64; 3], UrdfError> {
    let Some(text) = text else {
        return Ok(default);
    };
    let parts: Vec<&str> = text.split_whitespace().collect();
    let numbers: Result<Vec<f64>, _> = parts.iter().map(|p| p.parse::<f64>()).collect();
    match numbers {
        Ok(v) if v.len() == 3 && v.iter().all(|x| x.is_finite()) => Ok([v[0], v[1], v[2]]),
        _ => err(format!(
            "{what}=\"{text}\">, which must be three finite numbers separated by spaces"
        )),
    }
}

impl Urdf {
    /// Parses a robot description. Malformed XML, a root other than `<robot>`, a xacro file,
    /// a joint without name, parent or child, or a link attached by two joints is an error.
    pub fn parse(text: &str) -> Result<Urdf, UrdfError> {
        check_size(text.len())?;
        let doc = roxmltree::Document::parse(text).map_err(|e| {
            let hint = if text.contains("xacro:") {
                "; it looks like xacro: expand it first with `xacro FILE > robot.urdf`"
            } else {
                ""
            };
            UrdfError(format!("is malformed XML: {e}{hint}"))
        })?;
        let root = doc.root_element();
        if root.tag_name().name() != "robot" {
            return err(format!(
                "has root element <{}>, not <robot>: it is not a URDF",
                root.tag_name().name()
            ));
        }
        let is_xacro = |n: &roxmltree::Node| {
            n.tag_name()
                .namespace()
                .is_some_and(|ns| ns.contains("xacro"))
        };
        if let Some(x) = root.descendants().find(|n| n.is_element() && is_xacro(n)) {
            return err(format!(
                "uses xacro (<xacro:{}>); this node reads plain URDF: expand it first with `xacro FILE > robot.urdf`",
                x.tag_name().name()
            ));
        }
        let name = root.attribute("name").unwrap_or("").to_string();
        let mut links = BTreeSet::new();
        let mut joints: Vec<Joint> = Vec::new();
        let mut plugin_joints = Vec::new();
        for node in root.children().filter(|n| n.is_element()) {
            match node.tag_name().name() {
                "link" => {
                    let Some(l) = node.attribute("name") else {
                        return err("has a <link> without a name attribute");
                    };
                    if !links.insert(l.to_string()) {
                        return err(format!("defines link `{l}` twice"));
                    }
                }
                "joint" => joints.push(read_joint(&node)?),
                "gazebo" => plugin_joints.extend(thruster_plugin_joints(&node)),
                _ => {}
            }
        }
        let mut parent_joint = BTreeMap::new();
        let mut seen = BTreeSet::new();
        for (i, j) in joints.iter().enumerate() {
            if !seen.insert(j.name.as_str()) {
                return err(format!("defines joint `{}` twice", j.name));
            }
            if let Some(&other) = parent_joint.get(&j.child) {
                let other: &Joint = &joints[other];
                return err(format!(
                    "has link `{}` as the child of two joints, `{}` and `{}`: a URDF is a tree",
                    j.child, other.name, j.name
                ));
            }
            parent_joint.insert(j.child.clone(), i);
        }
        Ok(Urdf {
            name,
            links,
            joints,
            parent_joint,
            plugin_joints,
        })
    }

    /// The `<link>` names, sorted.
    pub fn links(&self) -> impl Iterator<Item = &str> {
        self.links.iter().map(String::as_str)
    }

    /// The joints, in document order.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    pub fn joint(&self, name: &str) -> Option<&Joint> {
        self.joints.iter().find(|j| j.name == name)
    }

    pub fn has_link(&self, name: &str) -> bool {
        self.links.contains(name)
    }

    /// The joint names, sorted (for error messages).
    pub fn joint_names(&self) -> Vec<&str> {
        let mut v: Vec<&str> = self.joints.iter().map(|j| j.name.as_str()).collect();
        v.sort();
        v
    }

    /// The joints the Thruster plugins name, document order.
    pub fn plugin_joints(&self) -> &[String] {
        &self.plugin_joints
    }

    /// The thruster joints by thruster_manager's rules: the union of both, sorted by name.
    /// None found is an error that says which rules ran and what the joints are.
    pub fn select(&self, rules: &Selection) -> Result<Vec<(String, FoundBy)>, UrdfError> {
        let mut found: BTreeMap<&str, FoundBy> = BTreeMap::new();
        if rules.use_gz_plugin {
            for j in &self.plugin_joints {
                if self.joint(j).is_none() {
                    return err(format!(
                        "has a <gazebo> Thruster plugin for joint `{j}`, which is not a <joint> of the URDF (joints: {})",
                        list(&self.joint_names())
                    ));
                }
                found.insert(j.as_str(), FoundBy::Plugin);
            }
        }
        if !rules.thruster_prefix.is_empty() {
            for j in &self.joints {
                if j.name.starts_with(&rules.thruster_prefix) {
                    let by = match found.get(j.name.as_str()) {
                        Some(FoundBy::Plugin) => FoundBy::Both,
                        _ => FoundBy::Prefix,
                    };
                    found.insert(j.name.as_str(), by);
                }
            }
        }
        if found.is_empty() {
            let mut tried = Vec::new();
            if rules.use_gz_plugin {
                tried.push(format!(
                    "urdf.use_gz_plugin found no <gazebo><plugin> named *{THRUSTER_PLUGIN}* with a <joint_name>"
                ));
            }
            if rules.thruster_prefix.is_empty() {
                tried.push("urdf.thruster_prefix is \"\" (off)".to_string());
            } else {
                tried.push(format!(
                    "no joint name starts with urdf.thruster_prefix \"{}\"",
                    rules.thruster_prefix
                ));
            }
            if !rules.use_gz_plugin {
                tried.push("urdf.use_gz_plugin is false".into());
            }
            return err(format!(
                "has no thrusters: {}; the joints are: {}",
                tried.join("; "),
                list(&self.joint_names())
            ));
        }
        Ok(found
            .into_iter()
            .map(|(j, by)| (j.to_string(), by))
            .collect())
    }

    /// The joints from `link` up to its root, nearest first, and the root link.
    fn chain_to_root(&self, link: &str, what: &str) -> Result<(Vec<usize>, String), UrdfError> {
        let mut chain = Vec::new();
        // A joint seen twice is a loop; a set, not a search of `chain`, keeps a deep chain
        // (tens of thousands of joints fit in MAX_URDF_BYTES) linear.
        let mut seen = vec![false; self.joints.len()];
        let mut at = link.to_string();
        loop {
            if !self.links.contains(&at) {
                return err(format!(
                    "has no <link> `{at}`, which the chain from {what} to the control frame needs"
                ));
            }
            let Some(&j) = self.parent_joint.get(&at) else {
                return Ok((chain, at));
            };
            if std::mem::replace(&mut seen[j], true) {
                return err(format!(
                    "has joint `{}` in a loop: a URDF is a tree",
                    self.joints[j].name
                ));
            }
            if chain.len() == MAX_CHAIN_DEPTH {
                return err(format!(
                    "has more than {MAX_CHAIN_DEPTH} joints between {what} and the root link (MAX_CHAIN_DEPTH)"
                ));
            }
            chain.push(j);
            at = self.joints[j].parent.clone();
        }
    }

    /// Pose of `link` in its root link's frame, every joint at zero, and that root.
    fn pose_in_root(&self, link: &str, what: &str) -> Result<(Isometry3<f64>, String), UrdfError> {
        let (chain, root) = self.chain_to_root(link, what)?;
        let mut pose = Isometry3::identity();
        for &j in chain.iter().rev() {
            pose *= origin(&self.joints[j]);
        }
        Ok((pose, root))
    }

    /// Position (m) and unit thrust axis of thruster joint `joint` in `control_frame`, every
    /// joint at zero: p and R·a.
    pub fn thruster_axis(
        &self,
        joint: &str,
        control_frame: &str,
    ) -> Result<([f64; 3], [f64; 3]), UrdfError> {
        let Some(j) = self.joint(joint) else {
            return err(format!(
                "has no joint `{joint}` (joints: {})",
                list(&self.joint_names())
            ));
        };
        let a = Vector3::from(j.axis);
        if !a.norm().is_finite() {
            return err(format!(
                "has joint `{joint}` with an axis too long to normalise (<axis xyz=\"{} {} {}\">)",
                j.axis[0], j.axis[1], j.axis[2]
            ));
        }
        if a.norm() < MIN_AXIS_NORM {
            return err(format!(
                "has joint `{joint}` with a zero axis (<axis xyz=\"{} {} {}\">): a thruster needs a thrust axis",
                j.axis[0], j.axis[1], j.axis[2]
            ));
        }
        if !self.links.contains(&j.child) {
            return err(format!(
                "has no <link> `{}`, the child of joint `{joint}`",
                j.child
            ));
        }
        if !self.links.contains(control_frame) {
            return err(format!(
                "has no link `{control_frame}` for urdf.control_frame (links: {})",
                list(&self.links().collect::<Vec<_>>())
            ));
        }
        let what = format!("joint `{joint}`");
        let (parent, root_j) = self.pose_in_root(&j.parent, &what)?;
        let (control, root_c) = self.pose_in_root(control_frame, "the control frame")?;
        if root_j != root_c {
            return err(format!(
                "has joint `{joint}` not connected to the control frame `{control_frame}`: its chain ends at link `{root_j}`, the control frame's at `{root_c}` (a joint is missing)"
            ));
        }
        let pose = control.inverse() * parent * origin(j);
        let u = pose.rotation * a.normalize();
        let p = pose.translation.vector;
        Ok(([p.x, p.y, p.z], [u.x, u.y, u.z]))
    }
}

/// A joint's `<origin>` as a transform: translation, then R = Rz(y)·Ry(p)·Rx(r).
fn origin(j: &Joint) -> Isometry3<f64> {
    let [r, p, y] = j.rpy;
    Isometry3::from_parts(
        Translation3::from(Vector3::from(j.xyz)),
        UnitQuaternion::from_euler_angles(r, p, y),
    )
}

fn read_joint(node: &roxmltree::Node) -> Result<Joint, UrdfError> {
    let Some(name) = node.attribute("name") else {
        return err("has a <joint> without a name attribute");
    };
    let child_attr = |tag: &str, attr: &str| {
        node.children()
            .find(|c| c.is_element() && c.tag_name().name() == tag)
            .map(|c| c.attribute(attr))
    };
    let link = |tag: &str| match child_attr(tag, "link") {
        Some(Some(l)) => Ok(l.to_string()),
        _ => err(format!("has joint `{name}` without <{tag} link=\"…\"/>")),
    };
    let parent = link("parent")?;
    let child = link("child")?;
    let at = |what: &str, e: UrdfError| UrdfError(format!("has joint `{name}` with <{what} {e}"));
    let xyz = triple(child_attr("origin", "xyz").flatten(), "xyz", [0.0; 3])
        .map_err(|e| at("origin", e))?;
    let rpy = triple(child_attr("origin", "rpy").flatten(), "rpy", [0.0; 3])
        .map_err(|e| at("origin", e))?;
    let axis = triple(child_attr("axis", "xyz").flatten(), "xyz", [1.0, 0.0, 0.0])
        .map_err(|e| at("axis", e))?;
    Ok(Joint {
        name: name.to_string(),
        kind: node.attribute("type").unwrap_or("").to_string(),
        parent,
        child,
        xyz,
        rpy,
        axis,
    })
}

/// The `<joint_name>`s of the Thruster plugins in one `<gazebo>` block.
fn thruster_plugin_joints(gazebo: &roxmltree::Node) -> Vec<String> {
    gazebo
        .children()
        .filter(|p| p.is_element() && p.tag_name().name() == "plugin")
        .filter(|p| {
            p.attribute("name")
                .is_some_and(|n| n.contains(THRUSTER_PLUGIN))
        })
        .flat_map(|p| {
            p.children()
                .filter(|c| c.is_element() && c.tag_name().name() == "joint_name")
                .filter_map(|c| c.text())
                .map(|t| t.trim().to_string())
                .filter(|t| !t.is_empty())
                .collect::<Vec<_>>()
        })
        .collect()
}

/// The thruster name of a joint: the joint name with every character other than an ASCII
/// letter, digit or underscore replaced by `_` (`rexrov/thruster_0_joint` →
/// `rexrov_thruster_0_joint`). A result that is still no ROS name token (it starts with a
/// digit, or has `__`, e.g. from `model::thruster`) is refused where the vehicle is read.
pub fn thruster_name(joint: &str) -> String {
    joint
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// `a, b, c`, shortened after 20 names (for messages).
pub fn list(names: &[&str]) -> String {
    if names.is_empty() {
        return "none".into();
    }
    if names.len() > 20 {
        return format!("{}, … ({} in all)", names[..20].join(", "), names.len());
    }
    names.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    const ROBOT: &str = r#"<robot name="r">
      <link name="base_link"/><link name="t"/>
      <joint name="thruster_a" type="continuous">
        <parent link="base_link"/><child link="t"/>
        <origin xyz="1 0 0" rpy="0 0 1.5707963267948966"/><axis xyz="2 0 0"/>
      </joint>
    </robot>"#;

    #[test]
    fn an_axis_is_rotated_by_the_joint_origin() {
        let u = Urdf::parse(ROBOT).unwrap();
        let (p, d) = u.thruster_axis("thruster_a", "base_link").unwrap();
        assert_eq!(p, [1.0, 0.0, 0.0]);
        assert!((d[0]).abs() < 1e-12 && (d[1] - 1.0).abs() < 1e-12 && d[2].abs() < 1e-12);
    }

    #[test]
    fn names_are_mapped_to_ros_tokens() {
        assert_eq!(
            thruster_name("rexrov/thruster_0_joint"),
            "rexrov_thruster_0_joint"
        );
        assert_eq!(thruster_name("a-b.c"), "a_b_c");
    }
}
