//! Fuzzing of every parser of user input, with proptest (stable Rust): the params-file YAML
//! loader (and the configuration built from what it reads), the `-p name:=value` parser, the
//! `--ros-args` command line (through everything the node does before DDS), the CLI's
//! `--wrench` parser and the URDF reader (and the vehicle built from a description).
//!
//! Each surface runs [`CASES`] cases (`FUZZ_CASES` overrides it) from structured generators
//! (documents, command lines and robots built from the grammar's pieces, mutations of the
//! shipped files, YAML bombs) mixed with arbitrary bytes. Every case must return (no panic:
//! proptest fails on one and shrinks it), an error must keep its one-line `Display` shape,
//! and no case may take longer than [`MAX_CASE_TIME`]. Each test prints its case count and
//! its slowest case (`cargo test --release --test fuzz -- --nocapture`).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use proptest::prelude::*;
use proptest::test_runner::{Config as ProptestConfig, TestRunner};
use rov_thrust_allocator::cli::parse_wrench;
use rov_thrust_allocator::config::{Config, Validation};
use rov_thrust_allocator::dof::Dof;
use rov_thrust_allocator::params::{self, parse_params_bytes, ParamValue, MAX_YAML_VALUES};
use rov_thrust_allocator::urdf::{Selection, Urdf};

/// Cases per surface.
const CASES: u32 = 100_000;

/// Longest a single case may take. Generous, for a shared 2-core machine under load (most
/// cases take microseconds, the largest generated ones milliseconds); a YAML bomb or a
/// quadratic walk would take seconds to hours.
const MAX_CASE_TIME: Duration = Duration::from_secs(2);

fn cases() -> u32 {
    std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(CASES)
}

/// Runs `strategy` for [`cases`] cases through `check`, timing each; prints and checks the
/// count and the slowest case.
fn fuzz<S: Strategy>(surface: &str, strategy: S, check: impl Fn(&S::Value))
where
    S::Value: std::fmt::Debug,
{
    let n = cases();
    let ran = AtomicU64::new(0);
    let slowest = Mutex::new((Duration::ZERO, String::new()));
    let mut runner = TestRunner::new(ProptestConfig {
        cases: n,
        // Regressions go to the regular proptest file beside this one.
        max_shrink_iters: 2_000,
        ..ProptestConfig::default()
    });
    let result = runner.run(&strategy, |input| {
        let start = Instant::now();
        check(&input);
        let took = start.elapsed();
        ran.fetch_add(1, Ordering::Relaxed);
        let mut s = slowest.lock().unwrap();
        if took > s.0 {
            *s = (took, format!("{input:?}").chars().take(200).collect());
        }
        prop_assert!(
            took < MAX_CASE_TIME,
            "{surface}: one case took {took:?} (> {MAX_CASE_TIME:?})"
        );
        Ok(())
    });
    if let Err(e) = result {
        panic!("{surface}: {e}");
    }
    let ran = ran.load(Ordering::Relaxed);
    let (time, input) = slowest.into_inner().unwrap();
    println!("fuzz: {surface}: {ran} cases, slowest {time:?} ({input})");
    assert!(
        ran >= u64::from(n),
        "{surface}: only {ran} of {n} cases ran"
    );
}

/// An error's text as a user sees it: not empty, no Rust debug output, and on one line
/// unless it echoes a line break of the input (`main` prints it through
/// [`params::one_line`], which escapes those).
fn assert_error_shape(surface: &str, text: &str, input: &[u8]) {
    assert!(!text.trim().is_empty(), "{surface}: empty error");
    assert!(
        !text.contains('\n')
            || input
                .iter()
                .any(|b| matches!(b, b'\n' | b'\r' | 0x85 | 0xa8)),
        "{surface}: a multi-line error for an input without line breaks: {text}"
    );
    assert!(!params::one_line(text).contains('\n'), "{surface}: {text}");
    assert!(
        !text.contains("panicked") && !text.contains("Some(") && !text.contains("Ok("),
        "{surface}: debug output in an error: {text}"
    );
}

// ------------------------------------------------------------------------------ YAML text

/// A few characters that matter to YAML, and a few that do not.
const YAML_CHARS: &[&str] = &[
    ":",
    ": ",
    "-",
    "- ",
    "[",
    "]",
    "{",
    "}",
    ",",
    "&a ",
    "*a",
    "!",
    "!!",
    "|",
    ">",
    "'",
    "\"",
    "#",
    "\n",
    "\n  ",
    "\n    ",
    "\t",
    " ",
    "%",
    "@",
    "`",
    "?",
    "~",
    "<<",
    "\\",
    "\u{0}",
    "\u{feff}",
    "é",
    "ros__parameters",
    "thrust_allocator",
    "/**",
    "---",
    "...",
];

/// A YAML scalar, as text: numbers at and beyond every limit, special floats, tags, quoting.
fn scalar() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<i64>().prop_map(|i| i.to_string()),
        any::<f64>().prop_map(|x| format!("{x:e}")),
        (-1e4..1e4f64).prop_map(|x| x.to_string()),
        prop::sample::select(vec![
            ".nan",
            ".NaN",
            ".inf",
            "-.inf",
            "+.inf",
            "1e999",
            "-1e999",
            "0x1F",
            "0o17",
            "0b101",
            "1_000",
            "99999999999999999999999",
            "-0",
            "-0.0",
            "1.",
            ".5",
            "true",
            "false",
            "yes",
            "no",
            "on",
            "off",
            "null",
            "~",
            "''",
            "\"\"",
            "\"\\u0000\"",
            "\"\\xff\"",
            "!!str 1",
            "!!float 3",
            "!!int 3.5",
            "!!binary aGk=",
            "!!bool yes",
            "!custom x",
            "!!null ''",
            "'it''s'",
            "\"a\\tb\"",
            "2001-12-14",
            "&x 1",
            "*x",
            "*undefined",
            "qp",
            "wls",
            "surge",
            "base_link",
        ])
        .prop_map(str::to_string),
        "[a-z_]{1,12}",
        "\\PC{0,16}".prop_map(|s| format!("{s:?}")),
    ]
}

/// A YAML value, as flow text: scalars, flow lists and maps, nested.
fn flow_value() -> impl Strategy<Value = String> {
    scalar().prop_recursive(4, 64, 8, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..8).prop_map(|v| format!("[{}]", v.join(", "))),
            prop::collection::vec(("[a-z_]{1,8}", inner.clone()), 0..6).prop_map(|v| {
                let items: Vec<String> = v.iter().map(|(k, x)| format!("{k}: {x}")).collect();
                format!("{{{}}}", items.join(", "))
            }),
            (0..3u8, inner.clone()).prop_map(|(n, v)| format!("&a{n} {v}")),
            (0..3u8).prop_map(|n| format!("*a{n}")),
        ]
    })
}

/// Parameter names the configuration reads, and near misses.
const KEYS: &[&str] = &[
    "method",
    "dofs",
    "thruster_names",
    "saturation",
    "dof_priority.surge",
    "dof_priority.yaw",
    "svd_floor",
    "body_frame",
    "wrench_timeout",
    "publish_thruster_topics",
    "use_sim_time",
    "urdf_file",
    "use_robot_description",
    "urdf.control_frame",
    "urdf.use_gz_plugin",
    "urdf.thruster_prefix",
    "thruster_defaults.max_thrust",
    "thruster_defaults.min_thrust",
    "thrusters.hfl.position",
    "thrusters.hfl.direction",
    "thrusters.hfl.min_thrust",
    "thrusters.hfl.max_thrust",
    "thrusters.hfl.weight",
    "thrusters.hfl.enabled",
    "thrusters.hfl.max_rate",
    "thrusters.hfl.curve",
    "thrusters.hfl.alpha_deg",
    "thrusters.hfl.distance",
    "thrusters.hfl.effectiveness",
    "thrusters.vert.max_thrust",
    "curves.c.thrust",
    "curves.c.command",
    "curves.c.unit",
    "metohd",
    "thrusters..x",
    "",
];

/// A block-style params file for `thrust_allocator` from keys and flow values; an extra
/// section or two, and the dotted keys written as nested maps.
fn params_doc() -> impl Strategy<Value = String> {
    (
        prop::sample::select(vec![
            "thrust_allocator",
            "/**",
            "/thrust_allocator",
            "other",
        ]),
        prop::collection::vec((prop::sample::select(KEYS), flow_value()), 0..12),
        any::<bool>(),
    )
        .prop_map(|(section, entries, nested)| {
            let mut doc = format!("{section}:\n  ros__parameters:\n");
            for (key, value) in entries {
                if nested {
                    let parts: Vec<&str> = key.split('.').collect();
                    for (depth, part) in parts.iter().enumerate() {
                        let indent = "  ".repeat(depth + 2);
                        if depth + 1 == parts.len() {
                            doc.push_str(&format!("{indent}{part}: {value}\n"));
                        } else {
                            doc.push_str(&format!("{indent}{part}:\n"));
                        }
                    }
                } else {
                    doc.push_str(&format!("    {key}: {value}\n"));
                }
            }
            doc
        })
}

/// Deep nesting, in flow and block style, past serde_yaml's recursion limit (128).
fn deep_doc() -> impl Strategy<Value = String> {
    (0..400usize, 0..3u8).prop_map(|(depth, style)| match style {
        0 => format!(
            "thrust_allocator:\n  ros__parameters:\n    x: {}1{}\n",
            "[".repeat(depth),
            "]".repeat(depth)
        ),
        1 => format!(
            "thrust_allocator:\n  ros__parameters:\n    x: {}1{}\n",
            "{a: ".repeat(depth),
            "}".repeat(depth)
        ),
        _ => {
            let mut doc = String::from("thrust_allocator:\n  ros__parameters:\n");
            for d in 0..depth {
                doc.push_str(&format!("{}k{d}:\n", " ".repeat(4 + d)));
            }
            doc.push_str(&format!("{}leaf: 1\n", " ".repeat(4 + depth)));
            doc
        }
    })
}

/// Long arrays of numbers, strings or mixed values (up to 20 000 elements).
fn huge_array_doc() -> impl Strategy<Value = String> {
    (0..20_000usize, 0..3u8).prop_map(|(n, kind)| {
        let item = |i: usize| match kind {
            0 => format!("{}.5", i),
            1 => format!("t{i}"),
            _ if i == n / 2 => "true".to_string(),
            _ => i.to_string(),
        };
        let items: Vec<String> = (0..n).map(item).collect();
        format!(
            "thrust_allocator:\n  ros__parameters:\n    thruster_names: [{}]\n",
            items.join(", ")
        )
    })
}

/// Anchors and aliases: "billion laughs" (each level `width` aliases of the one below) and
/// the quadratic form serde_yaml's own limit lets through (a wide anchor, many aliases).
fn bomb_doc() -> impl Strategy<Value = String> {
    prop_oneof![
        (1..12usize, 2..10usize).prop_map(|(levels, width)| {
            let mut doc = String::from("a0: &a0 [lol]\n");
            for l in 1..=levels {
                let refs = vec![format!("*a{}", l - 1); width].join(", ");
                doc.push_str(&format!("a{l}: &a{l} [{refs}]\n"));
            }
            doc.push_str(&format!(
                "thrust_allocator:\n  ros__parameters:\n    x: *a{levels}\n"
            ));
            doc
        }),
        (1..4000usize, 1..4000usize).prop_map(|(wide, aliases)| {
            let anchor = vec!["1"; wide].join(", ");
            let refs = vec!["*w"; aliases].join(", ");
            format!("w: &w [{anchor}]\nthrust_allocator:\n  ros__parameters:\n    x: [{refs}]\n")
        }),
        // Merge keys repeat a map under every key that merges it.
        (1..200usize).prop_map(|n| {
            let mut doc = String::from("base: &b {max_thrust: 1, min_thrust: -1}\n");
            doc.push_str("thrust_allocator:\n  ros__parameters:\n    thrusters:\n");
            for i in 0..n {
                doc.push_str(&format!("      t{i}: {{<<: *b}}\n"));
            }
            doc
        }),
    ]
}

/// The shipped params files.
fn shipped() -> Vec<String> {
    [
        "params/ukwial.yaml",
        "params/bluerov2.yaml",
        "params/bluerov2_heavy.yaml",
        "tests/data/sixteen_thrusters.yaml",
    ]
    .iter()
    .map(|p| {
        std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(p))
            .unwrap_or_else(|e| panic!("{p}: {e}"))
    })
    .collect()
}

/// One edit of a text: replace, insert or delete at a position (a fraction of its length).
#[derive(Clone, Debug)]
enum Edit {
    Replace(f64, String),
    Insert(f64, String),
    Delete(f64, usize),
    Duplicate(f64, usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    let piece = || {
        prop_oneof![
            prop::sample::select(YAML_CHARS).prop_map(str::to_string),
            scalar(),
        ]
    };
    prop_oneof![
        (0.0..1.0f64, piece()).prop_map(|(at, s)| Edit::Replace(at, s)),
        (0.0..1.0f64, piece()).prop_map(|(at, s)| Edit::Insert(at, s)),
        (0.0..1.0f64, 1..40usize).prop_map(|(at, n)| Edit::Delete(at, n)),
        (0.0..1.0f64, 1..200usize).prop_map(|(at, n)| Edit::Duplicate(at, n)),
    ]
}

/// `text` with `edits` applied, on byte positions (so it may stop being UTF-8).
fn mutate(text: &str, edits: &[Edit]) -> Vec<u8> {
    let mut b = text.as_bytes().to_vec();
    for e in edits {
        let at = |f: f64, len: usize| ((f * len as f64) as usize).min(len);
        match e {
            Edit::Replace(f, s) => {
                let i = at(*f, b.len());
                let end = (i + s.len()).min(b.len());
                b.splice(i..end, s.bytes());
            }
            Edit::Insert(f, s) => {
                let i = at(*f, b.len());
                b.splice(i..i, s.bytes());
            }
            Edit::Delete(f, n) => {
                let i = at(*f, b.len());
                let end = (i + n).min(b.len());
                b.drain(i..end);
            }
            Edit::Duplicate(f, n) => {
                let i = at(*f, b.len());
                let end = (i + n).min(b.len());
                let piece: Vec<u8> = b[i..end].to_vec();
                b.splice(end..end, piece);
            }
        }
    }
    b
}

/// Params-file bytes: arbitrary bytes, structured documents, mutations of the shipped files
/// (bytes, so non-UTF-8 too), deep nesting, long arrays and YAML bombs.
fn params_bytes() -> impl Strategy<Value = Vec<u8>> {
    let files = shipped();
    prop_oneof![
        3 => prop::collection::vec(any::<u8>(), 0..400),
        3 => params_doc().prop_map(String::into_bytes),
        4 => (prop::sample::select(files), prop::collection::vec(edit(), 1..6))
            .prop_map(|(f, e)| mutate(&f, &e)),
        1 => deep_doc().prop_map(String::into_bytes),
        1 => prop::collection::vec(prop::sample::select(YAML_CHARS), 0..60)
            .prop_map(|v| v.concat().into_bytes()),
        1 => (
            prop::collection::vec(any::<u8>(), 0..8),
            prop::sample::select(shipped()),
            0.0..1.0f64
        )
            .prop_map(|(bad, f, at)| {
                let mut b = f.into_bytes();
                let i = ((at * b.len() as f64) as usize).min(b.len());
                b.splice(i..i, bad.into_iter().map(|x| x | 0x80));
                b
            }),
        // Rarely: the expensive ones.
        1 => prop_oneof![
            1 => huge_array_doc(),
            3 => bomb_doc(),
        ]
        .prop_map(String::into_bytes),
    ]
}

#[test]
fn params_file_loader_never_panics_and_reports_errors_in_one_line() {
    fuzz("params-file YAML loader", params_bytes(), |bytes| {
        match parse_params_bytes(bytes, "thrust_allocator", "/") {
            Err(e) => assert_error_shape("params file", &e.to_string(), bytes),
            Ok(map) => {
                // What was read goes on into the configuration: it must refuse it with a
                // message naming the parameter, or accept it.
                if let Err(e) = Config::from_params_with(&map, Validation::Strict) {
                    let text = e.to_string();
                    assert_error_shape("configuration", &text, bytes);
                }
            }
        }
    });
}

/// A document whose aliases would expand to ~10⁷ values (a 40 KB file: serde_yaml's own
/// alias limit lets it through) is refused with our limit, and quickly.
#[test]
fn a_yaml_bomb_is_refused_by_the_value_limit() {
    let anchor = vec!["1"; 4000].join(", ");
    let refs = vec!["*w"; 4000].join(", ");
    let doc = format!("w: &w [{anchor}]\nthrust_allocator:\n  ros__parameters:\n    x: [{refs}]\n");
    let start = Instant::now();
    let e = parse_params_bytes(doc.as_bytes(), "thrust_allocator", "/")
        .expect_err("the bomb must be refused");
    let took = start.elapsed();
    let text = e.to_string();
    assert!(
        text.starts_with("invalid YAML: ")
            && text.contains(&format!("more than {MAX_YAML_VALUES} values")),
        "{text}"
    );
    println!("the 4000 x 4000 alias bomb was refused in {took:?}");
    assert!(took < MAX_CASE_TIME, "refusing the bomb took {took:?}");

    let laughs = (1..=9).fold(String::from("a0: &a0 [lol]\n"), |doc, l| {
        doc + &format!(
            "a{l}: &a{l} [{}]\n",
            vec![format!("*a{}", l - 1); 10].join(", ")
        )
    }) + "thrust_allocator:\n  ros__parameters:\n    x: *a9\n";
    let e = parse_params_bytes(laughs.as_bytes(), "thrust_allocator", "/")
        .expect_err("billion laughs must be refused");
    assert!(e.to_string().starts_with("invalid YAML: "), "{e}");
}

#[test]
fn a_params_file_that_is_not_utf8_is_refused_naming_the_byte() {
    let mut bytes = b"thrust_allocator:\n  ros__parameters:\n    method: q".to_vec();
    bytes.push(0xff);
    let e = parse_params_bytes(&bytes, "thrust_allocator", "/").unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid YAML: not UTF-8 text (invalid utf-8 sequence of 1 bytes from index 50)"
    );
}

// ----------------------------------------------------------------------- -p name:=value

/// The value side of `-p`: scalars, flow values, arbitrary text.
#[cfg(feature = "node")]
fn cli_value() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => flow_value(),
        1 => "\\PC{0,24}",
        1 => prop::collection::vec(prop::sample::select(YAML_CHARS), 0..12).prop_map(|v| v.concat()),
        1 => bomb_doc().prop_map(|d| d.replace('\n', " ")),
    ]
}

/// A whole `-p` rule: `[node:]name:=value`, or something near it.
#[cfg(feature = "node")]
fn param_rule() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => (
            prop::option::of(prop::sample::select(vec!["thrust_allocator", "other", "", "a:b"])),
            prop_oneof![prop::sample::select(KEYS).prop_map(str::to_string), "\\PC{0,10}"],
            prop::sample::select(vec![":=", "=", ":", ":=:=", ""]),
            cli_value(),
        )
            .prop_map(|(node, name, sep, value)| match node {
                Some(n) => format!("{n}:{name}{sep}{value}"),
                None => format!("{name}{sep}{value}"),
            }),
        1 => "\\PC{0,40}",
    ]
}

#[cfg(feature = "node")]
#[test]
fn param_override_parser_never_panics() {
    use rov_thrust_allocator::ros::args::{self, ArgError};
    fuzz("-p name:=value", param_rule(), |rule| {
        let value = rule.split_once(":=").map_or(rule.as_str(), |(_, v)| v);
        if let Err(e) = ParamValue::parse_cli(value) {
            assert_error_shape("-p value", &e, rule.as_bytes());
        }
        let argv = vec!["--ros-args".to_string(), "-p".to_string(), rule.clone()];
        match args::parse(&argv) {
            Ok(a) => {
                let p = &a.params[0];
                // A value that parsed prints as a ROS value (no panic in Display).
                let _ = p.value.to_string();
                assert!(rule.contains(":="), "{rule}: accepted without :=");
            }
            Err(e) => {
                let text = e.to_string();
                assert_error_shape("-p", &text, rule.as_bytes());
                assert!(
                    matches!(e, ArgError::BadRule { .. } | ArgError::BadParamValue { .. }),
                    "{rule}: {text}"
                );
                assert!(text.starts_with("-p '"), "{text}");
            }
        }
    });
}

// ---------------------------------------------------------------------------- --ros-args

/// One command-line token: a flag, a rule, a file, or anything.
#[cfg(feature = "node")]
fn token() -> impl Strategy<Value = String> {
    let ukwial = format!("{}/params/ukwial.yaml", env!("CARGO_MANIFEST_DIR"));
    prop_oneof![
        6 => prop::sample::select(vec![
            "--ros-args", "--", "-r", "--remap", "-p", "--param", "--params-file",
            "--log-level", "-e", "--enclave", "--enable-rosout-logs", "--disable-rosout-logs",
            "--enable-stdout-logs", "--disable-stdout-logs", "--log-config-file",
            "--log-file-name", "--enable-external-lib-logs", "--frobnicate", "-x", "",
        ])
        .prop_map(str::to_string),
        3 => param_rule(),
        3 => (
            prop::option::of(prop::sample::select(vec!["thrust_allocator", "x", ""])),
            prop::sample::select(vec![
                "__node", "__name", "__ns", "wrench", "/wrench", "~/wrench", "thrust_command",
                "/diagnostics", "", "a b", "{node}", "rt/x", "1abc", "a//b",
            ]),
            prop::sample::select(vec![":=", "="]),
            prop_oneof![
                prop::sample::select(vec![
                    "alloc", "/rov1", "rov1/", "/", "", "1bad", "a b", "~", "/a/b/c", "x__y",
                    "é", "/ns//x", "{node}/x", "~/p",
                ])
                .prop_map(str::to_string),
                "\\PC{0,12}",
            ],
        )
            .prop_map(|(node, from, sep, to)| match node {
                Some(n) => format!("{n}:{from}{sep}{to}"),
                None => format!("{from}{sep}{to}"),
            }),
        2 => prop::sample::select(vec![
            "debug", "INFO", "rcl:=warn", ":=warn", "loud", "x:=", "fatal",
        ])
        .prop_map(str::to_string),
        // A real params file, rarely: the whole start-up is then built.
        1 => Just(ukwial),
        1 => prop::sample::select(vec!["/nonexistent.yaml", "/dev/null", "/", "."])
            .prop_map(str::to_string),
        2 => "\\PC{0,16}",
    ]
}

#[cfg(feature = "node")]
#[test]
fn ros_args_parser_and_startup_never_panic() {
    use rov_thrust_allocator::ros::node::plan;
    fuzz(
        "--ros-args command line",
        prop::collection::vec(token(), 0..10),
        |argv| {
            // Everything the node does with its command line before DDS: arguments, names,
            // remaps, params files, -p overrides, configuration, allocator, topic names.
            if let Err(e) = plan(argv) {
                assert_error_shape("--ros-args", &e.to_string(), argv.concat().as_bytes());
            }
        },
    );
}

// ------------------------------------------------------------------------------- --wrench

fn wrench_text() -> impl Strategy<Value = String> {
    let part = (
        prop_oneof![
            prop::sample::select(vec![
                "surge", "sway", "heave", "roll", "pitch", "yaw", "SURGE", " yaw ", "x", "",
                "surge=", "é",
            ])
            .prop_map(str::to_string),
            "\\PC{0,6}",
        ],
        prop::sample::select(vec!["=", "==", ":", ""]),
        prop_oneof![
            any::<f64>().prop_map(|x| x.to_string()),
            (-1e3..1e3f64).prop_map(|x| format!("{x:.3}")),
            prop::sample::select(vec![
                "nan", "NaN", "inf", "-inf", "infinity", "1e999", "-1e999", "1e-999", "0x10", "",
                " ", "1,5", "1.5.5", "+3", "--3", "1_000", "٣",
            ])
            .prop_map(str::to_string),
            "\\PC{0,8}",
        ],
    )
        .prop_map(|(name, eq, value)| format!("{name}{eq}{value}"));
    prop_oneof![
        4 => prop::collection::vec(part, 0..8)
            .prop_map(|v| v.join(",")),
        1 => "\\PC{0,40}",
    ]
}

#[test]
fn wrench_parser_never_panics_and_accepts_only_finite_controlled_values() {
    let dof_sets: Vec<Vec<Dof>> = vec![
        Dof::ALL.to_vec(),
        vec![Dof::Surge, Dof::Sway, Dof::Heave, Dof::Yaw],
        vec![Dof::Surge],
    ];
    fuzz(
        "--wrench",
        (wrench_text(), prop::sample::select(dof_sets)),
        |(text, dofs)| match parse_wrench(text, dofs) {
            Ok(w) => {
                assert!(w.iter().all(|x| x.is_finite()), "{text}: {w:?}");
                for d in Dof::ALL {
                    if !dofs.contains(&d) {
                        assert_eq!(w[d.index()], 0.0, "{text}: uncontrolled {d:?} set");
                    }
                }
            }
            Err(e) => {
                assert_error_shape("--wrench", &e, text.as_bytes());
                assert!(e.starts_with("--wrench: "), "{e}");
            }
        },
    );
}

// ------------------------------------------------------------------------------------ URDF

/// An attribute value for `xyz`/`rpy`: three numbers, or not.
fn triple_text() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => prop::array::uniform3(-3.0..3.0f64).prop_map(|[a, b, c]| format!("{a} {b} {c}")),
        1 => prop::array::uniform3(any::<f64>()).prop_map(|[a, b, c]| format!("{a:e} {b:e} {c:e}")),
        1 => prop::sample::select(vec![
            "0 0 0", "1e308 1e308 1e308", "-1e308 1e308 0", "nan 0 0", "inf 0 0", "1 2", "1 2 3 4",
            "", "a b c", "0,0,1", "1e-320 0 0", "  1   0   0  ",
        ])
        .prop_map(str::to_string),
    ]
}

#[derive(Clone, Debug)]
struct JointSpec {
    name: usize,
    parent: usize,
    child: usize,
    xyz: Option<String>,
    rpy: Option<String>,
    axis: Option<String>,
    plugin: bool,
}

/// A robot from links and joints with random (often broken) topology: missing links, two
/// parents, loops, duplicate names; with and without Thruster plugins.
fn robot() -> impl Strategy<Value = String> {
    let joint = (
        0..12usize,
        0..10usize,
        0..10usize,
        prop::option::of(triple_text()),
        prop::option::of(triple_text()),
        prop::option::of(triple_text()),
        any::<bool>(),
    )
        .prop_map(|(name, parent, child, xyz, rpy, axis, plugin)| JointSpec {
            name,
            parent,
            child,
            xyz,
            rpy,
            axis,
            plugin,
        });
    (
        0..9usize,
        prop::collection::vec(joint, 0..10),
        prop::sample::select(vec!["robot", "Robot", "sdf"]),
        any::<bool>(),
    )
        .prop_map(|(links, joints, root, tree)| {
            let link = |i: usize| if i == 0 { "base_link".to_string() } else { format!("l{i}") };
            let mut x = format!("<{root} name=\"r\">\n");
            for i in 0..links {
                x.push_str(&format!("  <link name=\"{}\"/>\n", link(i)));
            }
            for (k, j) in joints.iter().enumerate() {
                // `tree`: child k+1 under an earlier link, a valid tree when the links exist.
                let (parent, child) = if tree { (j.parent % (k + 1), k + 1) } else { (j.parent, j.child) };
                x.push_str(&format!(
                    "  <joint name=\"thruster_{}\" type=\"continuous\">\n    <parent link=\"{}\"/><child link=\"{}\"/>\n",
                    j.name, link(parent), link(child)
                ));
                if j.xyz.is_some() || j.rpy.is_some() {
                    x.push_str("    <origin");
                    if let Some(v) = &j.xyz {
                        x.push_str(&format!(" xyz=\"{v}\""));
                    }
                    if let Some(v) = &j.rpy {
                        x.push_str(&format!(" rpy=\"{v}\""));
                    }
                    x.push_str("/>\n");
                }
                if let Some(a) = &j.axis {
                    x.push_str(&format!("    <axis xyz=\"{a}\"/>\n"));
                }
                x.push_str("  </joint>\n");
            }
            for j in joints.iter().filter(|j| j.plugin) {
                x.push_str(&format!(
                    "  <gazebo><plugin name=\"gz::sim::systems::Thruster\" filename=\"x\"><joint_name>thruster_{}</joint_name></plugin></gazebo>\n",
                    j.name
                ));
            }
            x.push_str(&format!("</{root}>\n"));
            x
        })
}

/// XML hazards: entity expansion, deep nesting, DTDs, bad encodings.
fn xml_hazard() -> impl Strategy<Value = String> {
    prop_oneof![
        (1..10usize, 2..10usize).prop_map(|(levels, width)| {
            let mut dtd = String::from("<!DOCTYPE robot [\n<!ENTITY e0 \"lol\">\n");
            for l in 1..=levels {
                dtd.push_str(&format!("<!ENTITY e{l} \"{}\">\n", format!("&e{};", l - 1).repeat(width)));
            }
            format!("{dtd}]>\n<robot name=\"&e{levels};\"><link name=\"base_link\"/></robot>")
        }),
        (0..3000usize).prop_map(|d| format!("<robot>{}{}</robot>", "<a>".repeat(d), "</a>".repeat(d))),
        Just("<!DOCTYPE robot [<!ENTITY a \"&a;\">]><robot name=\"&a;\"/>".to_string()),
        Just("<?xml version=\"1.0\" encoding=\"UTF-16\"?><robot/>".to_string()),
        Just("<robot xmlns:xacro=\"http://www.ros.org/wiki/xacro\"><xacro:macro name=\"m\"/></robot>".to_string()),
    ]
}

fn urdf_text() -> impl Strategy<Value = String> {
    let shipped = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("urdf/bluerov2_heavy.urdf"),
    )
    .expect("urdf/bluerov2_heavy.urdf");
    prop_oneof![
        5 => robot(),
        3 => prop::collection::vec(edit(), 1..6)
            .prop_map(move |e| String::from_utf8_lossy(&mutate(&shipped, &e)).into_owned()),
        1 => xml_hazard(),
        1 => "\\PC{0,200}",
    ]
}

#[test]
fn urdf_reader_never_panics_and_vehicles_from_it_are_finite() {
    let params = |prefix: &str| {
        let mut m = rov_thrust_allocator::params::ParamMap::new();
        m.insert("use_robot_description".into(), ParamValue::Bool(true));
        m.insert(
            "urdf.thruster_prefix".into(),
            ParamValue::String(prefix.into()),
        );
        m.insert("dofs".into(), ParamValue::StringArray(vec!["surge".into()]));
        m.insert(
            "thruster_defaults.min_thrust".into(),
            ParamValue::Double(-10.0),
        );
        m.insert(
            "thruster_defaults.max_thrust".into(),
            ParamValue::Double(10.0),
        );
        m
    };
    fuzz(
        "URDF reader",
        (
            urdf_text(),
            prop::sample::select(vec!["", "thruster_", "thruster_1"]),
        ),
        |(text, prefix)| {
            match Urdf::parse(text) {
                Err(e) => assert_error_shape("URDF", &e.to_string(), text.as_bytes()),
                Ok(u) => {
                    let rules = Selection {
                        use_gz_plugin: true,
                        thruster_prefix: prefix.to_string(),
                    };
                    if let Ok(joints) = u.select(&rules) {
                        for (j, _) in &joints {
                            match u.thruster_axis(j, "base_link") {
                                Ok(_) => {}
                                Err(e) => {
                                    assert_error_shape("URDF axis", &e.to_string(), text.as_bytes())
                                }
                            }
                        }
                    }
                }
            }
            // The whole way a description takes into a vehicle: every accepted mounting is
            // finite, within MAX_POSITION, with a unit axis.
            match Config::from_params_with_description(
                &params(prefix),
                Validation::AllowLostDofs,
                Some(text),
            ) {
                Err(e) => assert_error_shape("URDF configuration", &e.to_string(), text.as_bytes()),
                Ok(c) => {
                    let t = c.full_matrix();
                    assert!(t.iter().all(|x| x.is_finite()), "T not finite: {t}");
                }
            }
        },
    );
}

/// A chain of 30 000 joints (about 3.5 MiB, under the 4 MiB cap) with [`MAX_THRUSTERS`]
/// thrusters at its end is refused in bounded time, naming the limit; one of
/// `MAX_CHAIN_DEPTH` joints is read. Each thruster walks its chain to the root (the loop
/// check searched the walk so far: quadratic), so 64 walks of 30 000 joints held the node's
/// loop for seconds.
#[test]
fn a_deep_joint_chain_is_refused_in_bounded_time() {
    use rov_thrust_allocator::config::MAX_THRUSTERS;
    use rov_thrust_allocator::urdf::MAX_CHAIN_DEPTH;
    let chain = |n: usize| {
        let mut x = String::from("<robot name=\"deep\"><link name=\"base_link\"/>\n");
        for i in 1..=n {
            let parent = if i == 1 {
                "base_link".to_string()
            } else {
                format!("l{}", i - 1)
            };
            x.push_str(&format!(
                "<link name=\"l{i}\"/><joint name=\"j{i}\" type=\"fixed\"><parent link=\"{parent}\"/><child link=\"l{i}\"/><origin xyz=\"0.00001 0 0\"/></joint>\n"
            ));
        }
        for t in 0..MAX_THRUSTERS {
            x.push_str(&format!(
                "<joint name=\"thruster{t}\" type=\"continuous\"><parent link=\"l{n}\"/><child link=\"t{t}\"/></joint><link name=\"t{t}\"/>\n"
            ));
        }
        x + "</robot>"
    };
    let deep = chain(30_000);
    assert!(
        deep.len() < rov_thrust_allocator::urdf::MAX_URDF_BYTES,
        "{}",
        deep.len()
    );
    let start = Instant::now();
    let u = Urdf::parse(&deep).expect("the chain parses");
    for t in 0..MAX_THRUSTERS {
        let e = u
            .thruster_axis(&format!("thruster{t}"), "base_link")
            .expect_err("too deep");
        assert_eq!(
            e.to_string(),
            format!("has more than {MAX_CHAIN_DEPTH} joints between joint `thruster{t}` and the root link (MAX_CHAIN_DEPTH)")
        );
    }
    let took = start.elapsed();
    println!("30 000 joints, {MAX_THRUSTERS} thrusters: refused in {took:?}");
    assert!(took < DEEP_CHAIN_TIME, "the deep chain took {took:?}");

    // MAX_CHAIN_DEPTH joints from the root to a thruster: the thruster's parent link is
    // MAX_CHAIN_DEPTH - 1 joints deep.
    let u = Urdf::parse(&chain(MAX_CHAIN_DEPTH - 1)).expect("parses");
    let (p, d) = u.thruster_axis("thruster0", "base_link").expect("the axis");
    assert!(
        (p[0] - 0.00999).abs() < 1e-9 && d == [1.0, 0.0, 0.0],
        "{p:?} {d:?}"
    );
}

/// Bound of [`a_deep_joint_chain_is_refused_in_bounded_time`]: parsing 3.5 MiB of XML and 64
/// walks of `MAX_CHAIN_DEPTH` joints took 0.5 s and 1.6 s in two runs at load 15-18; the 64
/// quadratic walks of 30 000 joints were ~3·10¹⁰ steps.
const DEEP_CHAIN_TIME: Duration = Duration::from_secs(5);
