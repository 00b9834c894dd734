//! The user documents, README.md and docs/*.md, stay true to the code:
//!
//! * the parameter reference of docs/configuration.md is, as a whole, what
//!   `thrust_allocator docs params` prints from `src/config/docs.rs`, so a parameter without
//!   documentation fails here;
//! * every `console` example runs, and prints what the page shows (a line `...` stands for
//!   any number of lines: an excerpt);
//! * every offline command (`allocate`, `inspect`, `plot`, `docs`) in a `sh` block runs and
//!   succeeds, its output files written to a temporary directory;
//! * examples that need ROS 2, a live node or a recorded bag are not run: a console block says
//!   so on the line before its fence, `<!-- not run: REASON -->`, and a command in a `sh`
//!   block is one of `--ros-args`, `monitor`, `replay`. `not_run_examples_are_marked_and_listed`
//!   prints them all;
//! * the pages hold no development history: no "Issue" followed by a number;
//! * the README links every page of docs/ and stays short.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use rov_thrust_allocator::cli::docs::{parameter_reference, section_of};

/// The marker a console block carries on the line before its fence when it is not run.
const NOT_RUN: &str = "<!-- not run:";
/// Subcommands run from `sh` blocks: offline, deterministic, no input beyond the repository.
const OFFLINE: &[&str] = &["allocate", "inspect", "plot", "docs"];
/// The README's length limit (lines).
const README_MAX_LINES: usize = 450;

/// README.md and every docs/*.md, as (path relative to the repository, text).
fn pages() -> Vec<(String, String)> {
    let mut names = vec!["README.md".to_string()];
    let mut docs: Vec<String> = std::fs::read_dir(common::repo("docs"))
        .expect("docs/")
        .map(|e| {
            e.expect("docs/ entry")
                .file_name()
                .to_string_lossy()
                .into_owned()
        })
        .filter(|n| n.ends_with(".md"))
        .map(|n| format!("docs/{n}"))
        .collect();
    docs.sort();
    names.extend(docs);
    names
        .into_iter()
        .map(|n| {
            let text =
                std::fs::read_to_string(common::repo(&n)).unwrap_or_else(|e| panic!("{n}: {e}"));
            (n, text)
        })
        .collect()
}

/// A fenced code block.
struct Block {
    page: String,
    /// 1-based line of the opening fence.
    line: usize,
    lang: String,
    lines: Vec<String>,
    /// The reason given by a `<!-- not run: … -->` line just before the fence.
    not_run: Option<String>,
}

fn blocks(page: &str, text: &str) -> Vec<Block> {
    let mut out = Vec::new();
    let mut lines = text.lines().enumerate();
    let mut previous = "";
    while let Some((i, line)) = lines.next() {
        if let Some(lang) = line.strip_prefix("```") {
            let not_run = previous
                .trim()
                .strip_prefix(NOT_RUN)
                .map(|r| r.trim_end_matches("-->").trim().to_string());
            let mut body = Vec::new();
            for (_, l) in lines.by_ref() {
                if l.starts_with("```") {
                    break;
                }
                body.push(l.to_string());
            }
            out.push(Block {
                page: page.to_string(),
                line: i + 1,
                lang: lang.trim().to_string(),
                lines: body,
                not_run,
            });
            previous = "";
        } else {
            if !line.trim().is_empty() {
                previous = line;
            }
        }
    }
    out
}

/// Joins shell continuation lines (a trailing `\`).
fn logical_lines(lines: &[String]) -> Vec<String> {
    let mut out = Vec::new();
    let mut current = String::new();
    for l in lines {
        match l.trim_end().strip_suffix('\\') {
            Some(head) => {
                current.push_str(head.trim_end());
                current.push(' ');
            }
            None => {
                current.push_str(l.trim());
                out.push(std::mem::take(&mut current).trim().to_string());
            }
        }
    }
    if !current.trim().is_empty() {
        out.push(current.trim().to_string());
    }
    out
}

/// The binary's arguments when `line` runs it (`cargo run [FLAGS] -- ARGS`,
/// `thrust_allocator ARGS`, `target/release/thrust_allocator ARGS`), without a trailing
/// comment; None for any other command.
fn binary_args(line: &str) -> Option<Vec<String>> {
    let line = match line.find(" #") {
        Some(i) => &line[..i],
        None => line,
    };
    let rest = if line.starts_with("cargo run ") {
        &line[line.find(" -- ")? + 4..]
    } else if let Some(r) = line.strip_prefix("thrust_allocator ") {
        r
    } else {
        line.strip_prefix("target/release/thrust_allocator ")?
    };
    Some(rest.split_whitespace().map(str::to_string).collect())
}

fn run_binary(args: &[String], dir: &Path) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_thrust_allocator"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the binary runs");
    let mut text = String::from_utf8_lossy(&out.stdout).into_owned();
    text.push_str(&String::from_utf8_lossy(&out.stderr));
    (out.status.success(), text)
}

/// Whether `actual` is `expected`, line by line (trailing blanks ignored), where an expected
/// line `...` stands for any number of lines.
fn matches(expected: &[&str], actual: &[&str]) -> bool {
    match expected.split_first() {
        None => actual.is_empty(),
        Some((&"...", rest)) => (0..=actual.len()).any(|k| matches(rest, &actual[k..])),
        Some((e, rest)) => actual
            .split_first()
            .is_some_and(|(a, arest)| a.trim_end() == e.trim_end() && matches(rest, arest)),
    }
}

fn trimmed(text: &str) -> Vec<&str> {
    let mut v: Vec<&str> = text.lines().collect();
    while v.last().is_some_and(|l| l.trim().is_empty()) {
        v.pop();
    }
    v
}

/// A console block as (command line, its shown output).
fn console_examples(b: &Block) -> Vec<(String, Vec<String>)> {
    let mut out: Vec<(String, Vec<String>)> = Vec::new();
    let mut i = 0;
    while i < b.lines.len() {
        let l = &b.lines[i];
        if let Some(cmd) = l.strip_prefix("$ ") {
            let mut cmd = cmd.to_string();
            while cmd.trim_end().ends_with('\\') && i + 1 < b.lines.len() {
                cmd = format!(
                    "{} {}",
                    cmd.trim_end().trim_end_matches('\\').trim_end(),
                    b.lines[i + 1].trim()
                );
                i += 1;
            }
            out.push((cmd, Vec::new()));
        } else if let Some(last) = out.last_mut() {
            last.1.push(l.clone());
        } else {
            panic!(
                "{}:{}: console block does not start with `$ `",
                b.page, b.line
            );
        }
        i += 1;
    }
    out
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rov_readme_{}_{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn the_parameter_reference_is_what_docs_params_prints() {
    let page = std::fs::read_to_string(common::repo("docs/configuration.md"))
        .expect("docs/configuration.md");
    let shown = section_of(&page).unwrap_or_else(|e| panic!("docs/configuration.md: {e}"));
    let generated = parameter_reference();
    if shown != generated.trim_end() {
        let missing: Vec<&str> = generated
            .lines()
            .filter(|l| !shown.lines().any(|s| s == *l))
            .collect();
        let stale: Vec<&str> = shown
            .lines()
            .filter(|l| !generated.lines().any(|g| g == *l))
            .collect();
        panic!(
            "docs/configuration.md's parameter reference differs from src/config/docs.rs; \
             regenerate it: cargo run --release -- docs params --update docs/configuration.md\n\n\
             lines the code has and the page lacks:\n{}\n\nlines on the page the code no longer has:\n{}",
            missing.join("\n"),
            stale.join("\n")
        );
    }
    // The command the page names prints the same.
    let (ok, printed) = run_binary(&["docs".into(), "params".into()], &common::repo(""));
    assert!(ok, "docs params failed: {printed}");
    assert_eq!(printed, generated);
}

#[test]
fn docs_params_update_rewrites_only_the_generated_section() {
    let dir = temp_dir("update");
    let file = dir.join("page.md");
    let stale = format!(
        "# Page\n\nintro\n\n{}\n\noutro\n",
        parameter_reference()
            .replace("| `method` |", "| `methd` |")
            .trim_end()
    );
    std::fs::write(&file, &stale).unwrap();
    let (ok, out) = run_binary(
        &[
            "docs".into(),
            "params".into(),
            "--update".into(),
            file.display().to_string(),
        ],
        &dir,
    );
    assert!(ok, "docs params --update failed: {out}");
    let updated = std::fs::read_to_string(&file).unwrap();
    assert_eq!(
        updated,
        format!(
            "# Page\n\nintro\n\n{}\n\noutro\n",
            parameter_reference().trim_end()
        )
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn every_console_example_prints_what_the_page_shows() {
    let mut ran = 0;
    let mut failures = Vec::new();
    for (page, text) in pages() {
        for b in blocks(&page, &text)
            .iter()
            .filter(|b| b.lang == "console" && b.not_run.is_none())
        {
            for (cmd, shown) in console_examples(b) {
                let args = binary_args(&cmd).unwrap_or_else(|| {
                    panic!(
                        "{page}:{}: `{cmd}` does not run thrust_allocator; \
                         mark the block `{NOT_RUN} why -->` if it cannot run here",
                        b.line
                    )
                });
                assert!(
                    !args.iter().any(|a| a.contains(['\'', '"'])),
                    "{page}:{}: `{cmd}`: quoted arguments are not supported here",
                    b.line
                );
                let (_, actual) = run_binary(&args, &common::repo(""));
                let shown: Vec<&str> = shown.iter().map(String::as_str).collect();
                if !matches(&trimmed_slice(&shown), &trimmed(&actual)) {
                    failures.push(format!("{page}:{}: `{cmd}` now prints:\n{actual}", b.line));
                }
                ran += 1;
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
    assert!(ran >= 5, "only {ran} console examples found");
}

fn trimmed_slice<'a>(lines: &[&'a str]) -> Vec<&'a str> {
    let mut v = lines.to_vec();
    while v.last().is_some_and(|l| l.trim().is_empty()) {
        v.pop();
    }
    v
}

#[test]
fn every_offline_command_in_a_sh_block_runs() {
    let dir = temp_dir("sh");
    let mut ran = 0;
    for (page, text) in pages() {
        for b in blocks(&page, &text).iter().filter(|b| b.lang == "sh") {
            for line in logical_lines(&b.lines) {
                let Some(mut args) = binary_args(&line) else {
                    continue;
                };
                if !args.first().is_some_and(|a| OFFLINE.contains(&a.as_str())) {
                    continue;
                }
                // Outputs go to the temporary directory, not over the repository's files.
                let mut outputs = Vec::new();
                for i in 1..args.len() {
                    if args[i - 1] == "-o" || args[i - 1] == "--update" {
                        let name = Path::new(&args[i])
                            .file_name()
                            .expect("a file name")
                            .to_owned();
                        let target = dir.join(name);
                        if args[i - 1] == "--update" {
                            std::fs::copy(common::repo(&args[i]), &target).unwrap();
                        }
                        args[i] = target.display().to_string();
                        outputs.push(target);
                    }
                }
                let (ok, out) = run_binary(&args, &common::repo(""));
                assert!(ok, "{page}:{}: `{line}` failed:\n{out}", b.line);
                for o in outputs {
                    assert!(
                        o.exists(),
                        "{page}:{}: `{line}` wrote no {}",
                        b.line,
                        o.display()
                    );
                }
                ran += 1;
            }
        }
    }
    assert!(ran >= 2, "only {ran} offline commands found in sh blocks");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn not_run_examples_are_marked_and_listed() {
    let mut listed = Vec::new();
    for (page, text) in pages() {
        for b in blocks(&page, &text) {
            if let Some(reason) = &b.not_run {
                assert!(
                    !reason.is_empty(),
                    "{page}:{}: `{NOT_RUN} -->` must say why the example is not run",
                    b.line
                );
                listed.push(format!(
                    "{page}:{}: console block, not run: {reason}",
                    b.line
                ));
            }
            if b.lang == "sh" {
                for line in logical_lines(&b.lines) {
                    if let Some(args) = binary_args(&line) {
                        if !args.first().is_some_and(|a| OFFLINE.contains(&a.as_str())) {
                            listed.push(format!(
                                "{page}:{}: `{line}`: needs ROS 2, a live node or a bag",
                                b.line
                            ));
                        }
                    }
                }
            }
        }
    }
    eprintln!("examples not run by this test:\n  {}", listed.join("\n  "));
}

/// Whether `line` cites an issue: the word "Issue" or "issue", a space, then a digit.
fn cites_an_issue(line: &str) -> bool {
    let bytes = line.as_bytes();
    line.match_indices("ssue ").any(|(i, _)| {
        let word = i >= 1
            && matches!(bytes[i - 1], b'I' | b'i')
            && (i < 2 || !bytes[i - 2].is_ascii_alphanumeric());
        word && bytes.get(i + 5).is_some_and(u8::is_ascii_digit)
    })
}

#[test]
fn no_page_holds_development_history() {
    let mut found = Vec::new();
    for (page, text) in pages() {
        for (n, line) in text.lines().enumerate() {
            if cites_an_issue(line) {
                found.push(format!("{page}:{}: {line}", n + 1));
            }
        }
    }
    assert!(
        found.is_empty(),
        "user documents cite issues (history belongs in git log):\n{}",
        found.join("\n")
    );
}

#[test]
fn the_history_check_sees_issue_numbers_and_nothing_else() {
    assert!(cites_an_issue("see Issue 11, section 3"));
    assert!(cites_an_issue("(issue 7)"));
    assert!(!cites_an_issue("an issue with 3 thrusters"));
    assert!(!cites_an_issue("tissue 3"));
    assert!(!cites_an_issue("Issues 3"));
}

#[test]
fn the_readme_links_every_docs_page_and_stays_short() {
    let readme = std::fs::read_to_string(common::repo("README.md")).expect("README.md");
    for (page, _) in pages().into_iter().skip(1) {
        assert!(
            readme.contains(&format!("]({page}")),
            "README.md does not link {page}"
        );
    }
    let lines = readme.lines().count();
    assert!(
        lines <= README_MAX_LINES,
        "README.md has {lines} lines, more than {README_MAX_LINES}"
    );
}

#[test]
fn the_example_matcher_takes_dots_as_any_lines() {
    assert!(matches(&["a", "...", "d"], &["a", "b", "c", "d"]));
    assert!(matches(&["...", "c", "..."], &["a", "b", "c", "d"]));
    assert!(matches(&["a", "..."], &["a"]));
    assert!(!matches(&["a", "c"], &["a", "b", "c"]));
    assert!(!matches(&["a"], &["a", "b"]));
}
