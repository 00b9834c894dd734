//! The README's tables and figures that come from the code stay true.

mod common;

use rov_thrust_allocator::config::{ParamDoc, CURVE_PARAMETERS, PARAMETERS, THRUSTER_PARAMETERS};

fn table(prefix: &str, docs: &[ParamDoc]) -> String {
    let mut s = String::from(
        "| parameter | type | unit | default | read-only | meaning |\n|---|---|---|---|---|---|\n",
    );
    for d in docs {
        let unit = if d.unit.is_empty() { "-" } else { d.unit };
        let ro = if d.read_only { "yes" } else { "no" };
        s.push_str(&format!(
            "| `{prefix}{}` | {} | {} | {} | {} | {} |\n",
            d.name,
            d.ty,
            unit,
            d.default.replace('|', "\\|"),
            ro,
            d.description.replace('|', "\\|")
        ));
    }
    s
}

#[test]
fn readme_parameter_tables_match_the_code() {
    let readme = std::fs::read_to_string(common::repo("README.md")).expect("README.md");
    for (prefix, docs) in [
        ("", PARAMETERS),
        ("thrusters.<name>.", THRUSTER_PARAMETERS),
        ("curves.<curve>.", CURVE_PARAMETERS),
    ] {
        let t = table(prefix, docs);
        assert!(
            readme.contains(&t),
            "README.md lacks this table (generated from src/config.rs); paste it in:\n\n{t}"
        );
    }
}
