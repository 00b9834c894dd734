//! The README's tables and figures that come from the code stay true.

mod common;

use rov_thrust_allocator::config::{
    ParamDoc, CURVE_PARAMETERS, PARAMETERS, THRUSTER_DEFAULT_PARAMETERS, THRUSTER_PARAMETERS,
};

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
            d.default.to_string().replace('|', "\\|"),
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
        ("thruster_defaults.", THRUSTER_DEFAULT_PARAMETERS),
        ("curves.<curve>.", CURVE_PARAMETERS),
    ] {
        let t = table(prefix, docs);
        assert!(
            readme.contains(&t),
            "README.md lacks this table (generated from src/config/docs.rs); paste it in:\n\n{t}"
        );
    }
}

#[test]
fn readme_allocate_examples_are_what_the_binary_prints() {
    let readme = std::fs::read_to_string(common::repo("README.md")).expect("README.md");
    for args in [
        &[
            "allocate",
            "--params-file",
            "params/ukwial.yaml",
            "--wrench",
            "surge=300,sway=-50,yaw=10",
        ][..],
        &[
            "allocate",
            "--params-file",
            "params/bluerov2_heavy.yaml",
            "--method",
            "qp",
            "--wrench",
            "surge=150,heave=50,yaw=5",
        ][..],
        &[
            "allocate",
            "--params-file",
            "params/bluerov2_heavy.yaml",
            "--method",
            "walsh",
            "--wrench",
            "surge=60,sway=-20,heave=30,roll=2,pitch=-3,yaw=5",
        ][..],
    ] {
        let command = format!("$ cargo run --release -- {}", args.join(" "));
        assert!(
            readme.contains(&command),
            "README.md no longer shows `{command}`"
        );
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_thrust_allocator"))
            .args(args)
            .current_dir(common::repo(""))
            .output()
            .expect("the binary runs");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            readme.contains(text.trim_end()),
            "README.md shows other output for `{command}`; now it prints:\n{text}"
        );
    }
}

#[test]
fn readme_inspect_walsh_excerpt_is_what_the_binary_prints() {
    let readme = std::fs::read_to_string(common::repo("README.md")).expect("README.md");
    let command = "$ cargo run --release -- inspect --params-file params/bluerov2_heavy.yaml\n";
    assert!(
        readme.contains(command),
        "README.md no longer shows `{command}`"
    );
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_thrust_allocator"))
        .args(["inspect", "--params-file", "params/bluerov2_heavy.yaml"])
        .current_dir(common::repo(""))
        .output()
        .expect("the binary runs");
    let text = String::from_utf8_lossy(&out.stdout);
    // The walsh block: from "walsh: applies" to the blank line after it.
    let start = text
        .find("walsh: applies")
        .expect("walsh applies to the Heavy");
    let block = &text[start..start + text[start..].find("\n\n").unwrap()];
    assert!(
        readme.contains(&format!("{command}{block}\n```")),
        "README.md shows another walsh excerpt for `{command}`; now it prints:\n{block}"
    );
}
