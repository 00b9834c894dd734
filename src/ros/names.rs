//! ROS 2 name validation, expansion and remapping (pure), following
//! <https://design.ros2.org/articles/topic_and_service_names.html> and rcl's remap
//! rules: a rule applies when its `from`, expanded against the node, equals the
//! expanded topic name; the first matching rule wins; `to` is expanded the same way.

use super::args::{Remap, RosArgs};

/// The node's name when neither the command line nor a launch file renames it.
pub const DEFAULT_NODE_NAME: &str = "thrust_allocator";

/// A node's final name and namespace, after `__node:=` and `__ns:=` rules.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NodeIdentity {
    /// Base name, e.g. `thrust_allocator`.
    pub name: String,
    /// Absolute namespace, `/` or `/a/b` (no trailing slash).
    pub namespace: String,
}

impl NodeIdentity {
    /// Applies the `__node`/`__ns` rules of `args` to the default name; a rule with a
    /// node prefix applies only if the prefix equals the node's original name.
    pub fn from_args(args: &RosArgs) -> Result<NodeIdentity, String> {
        let applies =
            |node: &Option<String>| node.as_deref().is_none_or(|n| n == DEFAULT_NODE_NAME);
        let name = args
            .node_name_rules
            .iter()
            .find(|(node, _)| applies(node))
            .map_or(DEFAULT_NODE_NAME, |(_, name)| name.as_str());
        validate_node_name(name).map_err(|e| format!("-r __node:={name}: {e}"))?;
        let namespace = match args.namespace_rules.iter().find(|(node, _)| applies(node)) {
            Some((_, ns)) => normalize_namespace(ns).map_err(|e| format!("-r __ns:={ns}: {e}"))?,
            None => "/".to_string(),
        };
        Ok(NodeIdentity {
            name: name.to_string(),
            namespace,
        })
    }

    /// `/ns/name`.
    pub fn fully_qualified_name(&self) -> String {
        crate::params::fully_qualified_name(&self.name, &self.namespace)
    }

    /// Logger name as rcl forms it: the fully qualified name with `.` for `/`.
    pub fn logger_name(&self) -> String {
        self.fully_qualified_name()
            .trim_start_matches('/')
            .replace('/', ".")
    }

    /// Whether a rule's node prefix (`node:` in `-r node:a:=b`) selects this node.
    pub fn matches_prefix(&self, prefix: Option<&str>) -> bool {
        prefix.is_none_or(|p| p == self.name || p == self.fully_qualified_name())
    }

    /// Expands `name` (relative, absolute or `~/private`) to a fully qualified name.
    pub fn expand(&self, name: &str) -> Result<String, String> {
        let full = if name == "~" {
            self.fully_qualified_name()
        } else if let Some(rest) = name.strip_prefix("~/") {
            format!("{}/{rest}", self.fully_qualified_name())
        } else if name.starts_with('/') {
            name.to_string()
        } else if self.namespace == "/" {
            format!("/{name}")
        } else {
            format!("{}/{name}", self.namespace)
        };
        validate_absolute_topic(&full).map_err(|e| format!("'{name}' expands to '{full}', {e}"))?;
        Ok(full)
    }

    /// The fully qualified name of topic `name` after remapping.
    pub fn resolve_topic(&self, name: &str, remaps: &[Remap]) -> Result<String, String> {
        let full = self.expand(name)?;
        for rule in remaps
            .iter()
            .filter(|r| self.matches_prefix(r.node.as_deref()))
        {
            let from = self
                .expand(&rule.from)
                .map_err(|e| format!("remap rule '{}:={}': {e}", rule.from, rule.to))?;
            if from == full {
                return self
                    .expand(&rule.to)
                    .map_err(|e| format!("remap rule '{}:={}': {e}", rule.from, rule.to));
            }
        }
        Ok(full)
    }
}

fn validate_token(token: &str) -> Result<(), String> {
    let Some(first) = token.chars().next() else {
        return Err("contains an empty token (repeated or trailing '/')".to_string());
    };
    if first.is_ascii_digit() {
        return Err(format!("token '{token}' starts with a digit"));
    }
    if let Some(bad) = token
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_'))
    {
        return Err(format!(
            "token '{token}' contains '{bad}' (only letters, digits and '_' are allowed)"
        ));
    }
    if token.contains("__") {
        return Err(format!("token '{token}' contains a repeated '_'"));
    }
    Ok(())
}

/// A node base name: letters, digits and `_`, not starting with a digit.
pub fn validate_node_name(name: &str) -> Result<(), String> {
    if name.contains('/') {
        return Err(
            "a node name must not contain '/' (set the namespace with -r __ns:=/ns)".to_string(),
        );
    }
    validate_token(name).map_err(|e| format!("invalid node name: {e}"))
}

/// Makes a namespace absolute (rclcpp prepends `/` to a relative one) and validates it.
pub fn normalize_namespace(ns: &str) -> Result<String, String> {
    let ns = if ns.starts_with('/') {
        ns.to_string()
    } else {
        format!("/{ns}")
    };
    if ns == "/" {
        return Ok(ns);
    }
    if ns.ends_with('/') {
        return Err(format!("invalid namespace '{ns}': must not end with '/'"));
    }
    for token in ns[1..].split('/') {
        validate_token(token).map_err(|e| format!("invalid namespace '{ns}': {e}"))?;
    }
    Ok(ns)
}

fn validate_absolute_topic(full: &str) -> Result<(), String> {
    let Some(rest) = full.strip_prefix('/') else {
        return Err("which is not absolute".to_string());
    };
    if rest.is_empty() {
        return Err("which is empty".to_string());
    }
    for token in rest.split('/') {
        validate_token(token).map_err(|e| format!("which is not a valid topic name: {e}"))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(name: &str, ns: &str) -> NodeIdentity {
        NodeIdentity {
            name: name.into(),
            namespace: ns.into(),
        }
    }

    fn remap(node: Option<&str>, from: &str, to: &str) -> Remap {
        Remap {
            node: node.map(String::from),
            from: from.into(),
            to: to.into(),
        }
    }

    #[test]
    fn identity_defaults_and_rules() {
        let mut args = RosArgs::default();
        assert_eq!(
            NodeIdentity::from_args(&args),
            Ok(node("thrust_allocator", "/"))
        );
        args.node_name_rules
            .push((Some("other".into()), "ignored".into()));
        args.node_name_rules.push((None, "alloc".into()));
        args.namespace_rules.push((None, "rov1/sub".into()));
        assert_eq!(
            NodeIdentity::from_args(&args),
            Ok(node("alloc", "/rov1/sub"))
        );
    }

    #[test]
    fn identity_rejects_bad_names() {
        let mut args = RosArgs::default();
        args.node_name_rules.push((None, "9lives".into()));
        let e = NodeIdentity::from_args(&args).unwrap_err();
        assert!(e.contains("__node:=9lives") && e.contains("digit"), "{e}");
        let mut args = RosArgs::default();
        args.namespace_rules.push((None, "/a//b".into()));
        assert!(NodeIdentity::from_args(&args)
            .unwrap_err()
            .contains("__ns:=/a//b"));
        let mut args = RosArgs::default();
        args.namespace_rules.push((None, "/a/".into()));
        assert!(NodeIdentity::from_args(&args).is_err());
    }

    #[test]
    fn names_expand_against_namespace() {
        let n = node("alloc", "/rov1");
        assert_eq!(n.fully_qualified_name(), "/rov1/alloc");
        assert_eq!(n.logger_name(), "rov1.alloc");
        assert_eq!(n.expand("wrench").as_deref(), Ok("/rov1/wrench"));
        assert_eq!(n.expand("/diagnostics").as_deref(), Ok("/diagnostics"));
        assert_eq!(n.expand("~/status").as_deref(), Ok("/rov1/alloc/status"));
        assert_eq!(
            n.expand("thrusters/hfl/cmd_thrust").as_deref(),
            Ok("/rov1/thrusters/hfl/cmd_thrust")
        );
        let root = node("thrust_allocator", "/");
        assert_eq!(root.expand("wrench").as_deref(), Ok("/wrench"));
        assert!(root.expand("bad-name").is_err());
        assert!(root.expand("a//b").is_err());
    }

    #[test]
    fn remaps_first_match_wins_and_respect_node_prefix() {
        let n = node("alloc", "/rov1");
        let rules = vec![
            remap(Some("other"), "wrench", "/nope"),
            remap(None, "/rov1/wrench", "cmd"),
            remap(None, "wrench", "/later"),
            remap(Some("alloc"), "thrust_command", "/out/thrust"),
        ];
        assert_eq!(
            n.resolve_topic("wrench", &rules).as_deref(),
            Ok("/rov1/cmd")
        );
        assert_eq!(
            n.resolve_topic("thrust_command", &rules).as_deref(),
            Ok("/out/thrust")
        );
        assert_eq!(
            n.resolve_topic("achieved_wrench", &rules).as_deref(),
            Ok("/rov1/achieved_wrench")
        );
    }

    #[test]
    fn remap_to_an_invalid_name_is_an_error() {
        let n = node("alloc", "/");
        let e = n
            .resolve_topic("wrench", &[remap(None, "wrench", "bad name")])
            .unwrap_err();
        assert!(e.contains("remap rule 'wrench:=bad name'"), "{e}");
    }
}
