//! `plot`: the pictures are real SVG (parsed as XML) and PNG (decoded), with the panels,
//! series and polygon vertices asked for; the attainable slice's vertices match an independent
//! computation; bad input is an `error:` with exit code 2.

use std::path::{Path, PathBuf};

use rov_thrust_allocator::plot::{time_series, Panel, Series};

fn out_dir(test: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("plot")
        .join(test);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Every `<text>` element's text, in document order.
fn svg_texts(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text).expect("the SVG parses as XML");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .map(|n| n.text().unwrap_or("").trim().to_string())
        .collect()
}

/// Width, height and the number of pixels that are not white, of an RGB(A) PNG.
fn png_summary(path: &Path) -> (u32, u32, usize) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().expect("a PNG header");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("PNG pixel data");
    let channels = info.color_type.samples();
    assert!(channels >= 3, "colour type {:?}", info.color_type);
    let inked = buf[..info.buffer_size()]
        .chunks(channels)
        .filter(|px| px[..3] != [255, 255, 255])
        .count();
    (info.width, info.height, inked)
}

fn three_panels() -> Vec<Panel> {
    let line = |label: &str, k: f64| Series {
        label: label.into(),
        points: (0..50)
            .map(|i| (i as f64 * 0.1, k * (i as f64 * 0.1).sin()))
            .collect(),
        dots: false,
        color: None,
    };
    vec![
        Panel {
            title: "surge".into(),
            y_label: "surge [N]".into(),
            series: vec![line("desired", 100.0), line("wls", 90.0), line("qp", 95.0)],
        },
        Panel {
            title: "yaw".into(),
            y_label: "yaw [N·m]".into(),
            series: vec![line("desired", 10.0), line("wls", 9.0)],
        },
        Panel {
            title: "flat".into(),
            y_label: "heave [N]".into(),
            series: vec![Series {
                label: "constant".into(),
                points: vec![(0.0, 3.0), (4.9, 3.0), (f64::NAN, 1.0)],
                dots: false,
                color: None,
            }],
        },
    ]
}

#[test]
fn time_series_svg_has_one_title_per_panel_and_one_legend_entry_per_series() {
    let dir = out_dir("time_series_svg");
    let path = dir.join("report.svg");
    time_series(&path, "replay of dive 7", "time [s]", &three_panels()).unwrap();
    let texts = svg_texts(&path);
    let count = |s: &str| texts.iter().filter(|t| *t == s).count();
    assert_eq!(count("replay of dive 7"), 1);
    for title in ["surge", "yaw", "flat"] {
        assert_eq!(count(title), 1, "panel title {title} in {texts:?}");
    }
    // The legends: desired in two panels, wls in two, qp and constant in one.
    assert_eq!(count("desired"), 2);
    assert_eq!(count("wls"), 2);
    assert_eq!(count("qp"), 1);
    assert_eq!(count("constant"), 1);
    // One x-axis label per panel, each panel's own y label.
    assert_eq!(count("time [s]"), 3);
    assert_eq!(count("yaw [N·m]"), 1);
    // Six lines drawn, and six legend samples: polylines with more than 2 points are the lines.
    let text = std::fs::read_to_string(&path).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let long_lines = doc
        .descendants()
        .filter(|n| n.has_tag_name("polyline"))
        .filter(|n| {
            n.attribute("points")
                .unwrap_or("")
                .split_whitespace()
                .count()
                > 2
        })
        .count();
    assert_eq!(
        long_lines, 5,
        "the five 50-point lines (the flat one has 2 points)"
    );
}

#[test]
fn time_series_png_is_decodable_with_the_stacked_size_and_ink() {
    let dir = out_dir("time_series_png");
    let path = dir.join("report.png");
    time_series(&path, "replay", "time [s]", &three_panels()).unwrap();
    let (w, h, inked) = png_summary(&path);
    assert_eq!((w, h), (1000, 40 + 3 * 260));
    // Lines, axes and text: far more than a blank canvas, far less than a filled one.
    assert!(
        inked > 5_000 && inked < (w * h) as usize / 2,
        "{inked} inked pixels"
    );
}

#[test]
fn time_series_refuses_an_unknown_extension_and_no_panels_naming_the_file() {
    let dir = out_dir("time_series_errors");
    let e = time_series(&dir.join("r.pdf"), "t", "s", &three_panels()).unwrap_err();
    assert!(
        e.to_string()
            .contains("r.pdf: unknown picture format `.pdf`"),
        "{e}"
    );
    let e = time_series(&dir.join("r.svg"), "t", "s", &[]).unwrap_err();
    assert!(
        e.to_string().ends_with("r.svg: nothing to plot: no panel"),
        "{e}"
    );
    assert!(!dir.join("r.pdf").exists() && !dir.join("r.svg").exists());
    let e = time_series(&dir.join("no/such/dir/r.png"), "t", "s", &three_panels()).unwrap_err();
    assert!(e.to_string().contains("does not exist"), "{e}");
}

// ---- `thrust_allocator plot` -------------------------------------------------------------

use std::process::{Command, Output};

use nalgebra::{DMatrix, DVector};
use rov_thrust_allocator::config::Config;
use rov_thrust_allocator::dof::Dof;

fn repo(rel: &str) -> String {
    format!("{}/{rel}", env!("CARGO_MANIFEST_DIR"))
}

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_thrust_allocator"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn json_of(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

fn config_of(file: &str) -> Config {
    let map = rov_thrust_allocator::params::load_param_files(
        &[PathBuf::from(file)],
        "thrust_allocator",
        "/",
    )
    .unwrap();
    Config::from_params(&map).unwrap()
}

/// The slice by brute force, independent of the LP refinement: every vertex of the lifted
/// polytope {f : lb ≤ f ≤ ub, T_h f = held} puts all but a set S of thrusters on a limit, with
/// S's columns of T_h independent and S's thrusts solved from the held rows (within limits).
/// The slice is the convex hull of those vertices' (T_x f, T_y f).
fn brute_force_slice(config: &Config, x: Dof, y: Dof, held: &[(Dof, f64)]) -> Vec<[f64; 2]> {
    let t = config.allocation_matrix();
    let k = t.ncols();
    let row = |d: Dof| config.dofs.iter().position(|&c| c == d).unwrap();
    let en = config.enabled_indices();
    let lb: Vec<f64> = en
        .iter()
        .map(|&i| config.limits_at(i, config.supply_voltage).0)
        .collect();
    let ub: Vec<f64> = en
        .iter()
        .map(|&i| config.limits_at(i, config.supply_voltage).1)
        .collect();
    let rows: Vec<usize> = held.iter().map(|&(d, _)| row(d)).collect();
    let h = rows.len();
    let mut points = Vec::new();
    for free_mask in 0u32..(1 << k) {
        let free: Vec<usize> = (0..k).filter(|j| free_mask & (1 << j) != 0).collect();
        if free.len() > h {
            continue;
        }
        let bound: Vec<usize> = (0..k).filter(|j| free_mask & (1 << j) == 0).collect();
        for limits in 0u32..(1 << bound.len()) {
            let mut f = vec![0.0; k];
            for (b, &j) in bound.iter().enumerate() {
                f[j] = if limits & (1 << b) != 0 { ub[j] } else { lb[j] };
            }
            let rhs = DVector::from_iterator(
                h,
                (0..h).map(|r| held[r].1 - (0..k).map(|j| t[(rows[r], j)] * f[j]).sum::<f64>()),
            );
            if !free.is_empty() {
                let a = DMatrix::from_fn(h, free.len(), |r, c| t[(rows[r], free[c])]);
                if a.rank(1e-9) < free.len() {
                    continue;
                }
                let sol = a.clone().svd(true, true).solve(&rhs, 1e-12).unwrap();
                if (&a * &sol - &rhs).norm() > 1e-7 {
                    continue;
                }
                for (c, &j) in free.iter().enumerate() {
                    f[j] = sol[c];
                }
            } else if rhs.norm() > 1e-7 {
                continue;
            }
            if (0..k).any(|j| f[j] < lb[j] - 1e-9 || f[j] > ub[j] + 1e-9) {
                continue;
            }
            let dot = |r: usize| (0..k).map(|j| t[(r, j)] * f[j]).sum::<f64>();
            points.push([dot(row(x)), dot(row(y))]);
        }
    }
    convex_hull(points)
}

/// Andrew's monotone chain; counter-clockwise, collinear points dropped.
fn convex_hull(mut p: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    p.sort_by(|a, b| a.partial_cmp(b).unwrap());
    p.dedup_by(|a, b| (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9);
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let scale = p
        .iter()
        .fold(1.0_f64, |m, q| m.max(q[0].abs()).max(q[1].abs()));
    let mut hull: Vec<[f64; 2]> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 1e-9 * scale * scale
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// Same polygon: same number of vertices, each within `tol` of one of the other's.
fn assert_same_polygon(got: &[[f64; 2]], want: &[[f64; 2]], tol: f64) {
    assert_eq!(got.len(), want.len(), "got {got:?}\nwant {want:?}");
    for w in want {
        assert!(
            got.iter()
                .any(|g| (g[0] - w[0]).abs() < tol && (g[1] - w[1]).abs() < tol),
            "vertex {w:?} missing from {got:?}"
        );
    }
}

fn vertices_of(v: &serde_json::Value) -> Vec<[f64; 2]> {
    v["vertices"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
        .collect()
}

#[test]
fn a_two_dof_file_slice_is_the_hull_of_all_projected_thrust_box_corners() {
    // dofs [surge, yaw] only: nothing is held, so the slice is the projection of the whole
    // thrust box, the convex hull of its 2^6 corners.
    let dir = out_dir("two_dof");
    let text = std::fs::read_to_string(repo("params/bluerov2.yaml"))
        .unwrap()
        .replace(
            "dofs: [surge, sway, heave, roll, yaw]",
            "dofs: [surge, yaw]",
        )
        // The copy lives elsewhere: its T200 tables by absolute path.
        .replace(
            "file: ../data/",
            &format!("file: {}/data/", env!("CARGO_MANIFEST_DIR")),
        );
    assert!(text.contains("dofs: [surge, yaw]"));
    let file = dir.join("two_dof.yaml");
    std::fs::write(&file, text).unwrap();
    let file = file.to_str().unwrap();
    let out = dir.join("slice.svg");
    let v = json_of(&run(&[
        "plot",
        "attainable",
        "--params-file",
        file,
        "--x",
        "surge",
        "--y",
        "yaw",
        "--json",
        "-o",
        out.to_str().unwrap(),
    ]));
    assert_eq!(v["held"], serde_json::json!({}));
    let config = config_of(file);
    let t = config.allocation_matrix();
    let k = t.ncols();
    let corners: Vec<[f64; 2]> = (0u32..1 << k)
        .map(|bits| {
            let f: Vec<f64> = (0..k)
                .map(|j| {
                    let (lo, hi) =
                        config.limits_at(config.enabled_indices()[j], config.supply_voltage);
                    if bits & (1 << j) != 0 {
                        hi
                    } else {
                        lo
                    }
                })
                .collect();
            let dot = |r: usize| (0..k).map(|j| t[(r, j)] * f[j]).sum::<f64>();
            [dot(0), dot(1)]
        })
        .collect();
    let want = convex_hull(corners);
    let got = vertices_of(&v);
    assert!(want.len() >= 4, "{want:?}");
    assert_same_polygon(&got, &want, 1e-6);
    // The SVG's polygon has exactly those vertices.
    let svg = std::fs::read_to_string(&out).unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let polygons: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("polygon"))
        .collect();
    assert_eq!(polygons.len(), 1);
    let n = polygons[0]
        .attribute("points")
        .unwrap()
        .split_whitespace()
        .count();
    assert_eq!(n, want.len());
}

#[test]
fn slices_with_held_dofs_match_brute_force_vertex_enumeration() {
    // BlueROV2 Heavy (8 thrusters, 6 DOFs): surge–yaw with sway, heave, roll, pitch held,
    // once at 0 and once at values that change the shape; BlueROV2 heave–roll.
    let cases: &[(&str, &str, &str, &str)] = &[
        ("params/bluerov2_heavy.yaml", "surge", "yaw", ""),
        (
            "params/bluerov2_heavy.yaml",
            "surge",
            "yaw",
            "sway=40,heave=-30,roll=2",
        ),
        ("params/bluerov2_heavy.yaml", "heave", "pitch", "surge=60"),
        ("params/bluerov2.yaml", "heave", "roll", "surge=20,yaw=3"),
        ("params/ukwial.yaml", "surge", "sway", ""),
    ];
    let dir = out_dir("brute_force");
    for (i, &(file, x, y, fix)) in cases.iter().enumerate() {
        let out = dir.join(format!("s{i}.svg"));
        let mut args = vec![
            "plot",
            "attainable",
            "--params-file",
            file,
            "--x",
            x,
            "--y",
            y,
            "--json",
            "-o",
        ];
        let out_s = out.to_str().unwrap().to_string();
        args.push(&out_s);
        if !fix.is_empty() {
            args.extend(["--fix", fix]);
        }
        let file_abs = repo(file);
        args[3] = &file_abs;
        let v = json_of(&run(&args));
        let config = config_of(&file_abs);
        let held: Vec<(Dof, f64)> = v["held"]
            .as_object()
            .unwrap()
            .iter()
            .map(|(d, val)| (Dof::parse(d).unwrap(), val.as_f64().unwrap()))
            .collect();
        assert_eq!(held.len(), config.dofs.len() - 2, "{file}");
        let want = brute_force_slice(
            &config,
            Dof::parse(x).unwrap(),
            Dof::parse(y).unwrap(),
            &held,
        );
        let got = vertices_of(&v);
        assert!(got.len() >= 4, "{file}: {got:?}");
        let scale = want
            .iter()
            .fold(1.0_f64, |m, p| m.max(p[0].abs()).max(p[1].abs()));
        assert_same_polygon(&got, &want, 1e-6 * scale);
        eprintln!("{file} {x}-{y} held {fix:?}: {} vertices", got.len());
    }
}

#[test]
fn the_request_png_has_the_size_and_ink_and_the_svg_one_legend_entry_per_method() {
    let dir = out_dir("request");
    let file = repo("params/bluerov2_heavy.yaml");
    for ext in ["svg", "png"] {
        let out = dir.join(format!("a.{ext}"));
        let v = json_of(&run(&[
            "plot",
            "attainable",
            "--params-file",
            &file,
            "--x",
            "surge",
            "--y",
            "yaw",
            "--wrench",
            "surge=300,yaw=40",
            "--method",
            "wls,pseudoinverse,qp",
            "--saturation",
            "scale",
            "--json",
            "-o",
            out.to_str().unwrap(),
        ]));
        assert_eq!(v["desired"], serde_json::json!([300.0, 40.0]));
        // scale keeps the direction of the request: yaw/surge = 40/300.
        let pi = &v["achieved"]["pseudoinverse"];
        let (ax, ay) = (pi[0].as_f64().unwrap(), pi[1].as_f64().unwrap());
        assert!(
            ax > 0.0 && ax < 300.0 && (ay / ax - 40.0 / 300.0).abs() < 1e-6,
            "{pi}"
        );
        if ext == "svg" {
            let texts = svg_texts(&out);
            for label in [
                "wls: achieved",
                "pseudoinverse: achieved",
                "qp: achieved",
                "desired",
            ] {
                assert_eq!(
                    texts.iter().filter(|t| *t == label).count(),
                    1,
                    "{label} in {texts:?}"
                );
            }
            assert!(
                texts.iter().any(|t| t == "surge [N]") && texts.iter().any(|t| t == "yaw [N·m]")
            );
            let title = texts.iter().find(|t| t.contains("attainable")).unwrap();
            assert_eq!(
                title,
                "bluerov2_heavy.yaml: attainable surge-yaw, held sway=0 N, heave=0 N, roll=0 N·m, pitch=0 N·m"
            );
        } else {
            let (w, h, inked) = png_summary(&out);
            assert_eq!((w, h), (900, 760));
            assert!(inked > 10_000 && inked < (w * h) as usize / 2, "{inked}");
        }
    }
}

#[test]
fn the_thruster_layout_draws_every_name_in_both_views_svg_and_png() {
    let dir = out_dir("thrusters");
    for (file, urdf) in [
        ("params/bluerov2_heavy.yaml", None),
        (
            "params/bluerov2_heavy_urdf.yaml",
            Some("urdf/bluerov2_heavy.urdf"),
        ),
    ] {
        let config_file = repo(file);
        for ext in ["svg", "png"] {
            let out = dir.join(format!("{}.{ext}", file.replace('/', "_")));
            let mut args = vec!["plot", "thrusters", "--params-file", &config_file, "-o"];
            let out_s = out.to_str().unwrap().to_string();
            args.push(&out_s);
            let urdf_abs = urdf.map(repo);
            if let Some(u) = &urdf_abs {
                args.extend(["--urdf", u]);
            }
            let o = run(&args);
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            if ext == "svg" {
                let texts = svg_texts(&out);
                for name in [
                    "front_starboard",
                    "front_port",
                    "rear_starboard",
                    "rear_port",
                    "vertical_front_starboard",
                    "vertical_front_port",
                    "vertical_rear_starboard",
                    "vertical_rear_port",
                ] {
                    assert_eq!(
                        texts.iter().filter(|t| *t == name).count(),
                        2,
                        "{name} in {texts:?}"
                    );
                }
                assert!(texts.iter().any(|t| t == "top view (x-y), seen from +z"));
                assert!(texts.iter().any(|t| t == "side view (x-z), seen from -y"));
                assert!(texts.iter().any(|t| t.contains("x forward, y left, z up")));
            } else {
                let (w, h, inked) = png_summary(&out);
                assert_eq!((w, h), (1400, 760));
                assert!(inked > 10_000 && inked < (w * h) as usize / 2, "{inked}");
            }
        }
    }
}

#[test]
fn bad_plot_input_is_an_error_naming_the_flag_with_exit_code_2() {
    let dir = out_dir("bad");
    let file = repo("params/bluerov2.yaml");
    let svg = dir.join("x.svg");
    let svg = svg.to_str().unwrap();
    let pdf = dir.join("x.pdf");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--x", "surgeon", "--y", "yaw", "-o", svg], "--x: `surgeon` is not a DOF"),
        (vec!["--x", "surge", "--y", "pitch", "-o", svg], "--y: pitch is not controlled by this vehicle file (dofs: surge, sway, heave, roll, yaw)"),
        (vec!["--x", "yaw", "--y", "yaw", "-o", svg], "--x and --y are both yaw"),
        (vec!["--x", "surge", "--y", "yaw", "-o", pdf.to_str().unwrap()], "unknown picture format `.pdf`"),
        (vec!["--x", "surge", "--y", "yaw", "--fix", "yaw=3", "-o", svg], "--fix: yaw is an axis of the plot"),
        (vec!["--x", "surge", "--y", "yaw", "--fix", "pitch=3", "-o", svg], "--fix: pitch is not controlled"),
        (vec!["--x", "surge", "--y", "yaw", "--fix", "heave=5000", "-o", svg], "--fix: the slice is empty: no thrust within the limits holds sway=0 N, heave=5000 N, roll=0 N·m"),
        (vec!["--x", "surge", "--y", "yaw", "--wrench", "surge=1,sway=900", "-o", svg], "--wrench (its values hold the DOFs --fix leaves out): the slice is empty: no thrust within the limits holds sway=900 N"),
        (vec!["--x", "surge", "--y", "yaw", "--wrench", "surge=abc", "-o", svg], "--wrench: surge = `abc` is not a number"),
        (vec!["--x", "surge", "--y", "yaw", "--wrench", "surge=1", "--method", "wls,fast", "-o", svg], "--method:"),
    ];
    for (extra, want) in cases {
        let mut args = vec!["plot", "attainable", "--params-file", &file];
        args.extend(extra.iter().copied());
        let out = run(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.starts_with("error: ") && err.contains(want),
            "{args:?}: {err}"
        );
        assert!(
            !Path::new(svg).exists() && !pdf.exists(),
            "{args:?} wrote a picture"
        );
    }
    let out = run(&["plot", "thrusters", "--params-file", &file, "-o", "t.jpeg"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("-o: t.jpeg: unknown picture format `.jpeg`")
    );
}

#[test]
fn the_readme_plot_figures_are_what_the_binary_computes() {
    // README "### Plots": the commands it shows, and the numbers it quotes from them.
    let readme = std::fs::read_to_string(repo("README.md")).unwrap();
    for cmd in [
        "plot attainable --params-file params/bluerov2_heavy.yaml --x surge --y yaw \\\n    --wrench surge=300,yaw=40 --method wls,qp,pseudoinverse --saturation scale \\\n    -o docs/img/attainable_bluerov2_heavy.png",
        "plot thrusters --params-file params/bluerov2_heavy.yaml \\\n    -o docs/img/thrusters_bluerov2_heavy.png",
    ] {
        assert!(readme.contains(cmd), "README lacks `{cmd}`");
    }
    for quoted in [
        "(±129.180 N, 0) and (0, ±31.003 N·m)",
        "(129.180 N, 0 N·m)",
        "(72.564 N, 9.675 N·m)",
    ] {
        assert!(readme.contains(quoted), "README lacks {quoted}");
    }
    let dir = out_dir("readme");
    let out = dir.join("a.svg");
    let v = json_of(&run(&[
        "plot",
        "attainable",
        "--params-file",
        &repo("params/bluerov2_heavy.yaml"),
        "--x",
        "surge",
        "--y",
        "yaw",
        "--wrench",
        "surge=300,yaw=40",
        "--method",
        "wls,qp,pseudoinverse",
        "--saturation",
        "scale",
        "--json",
        "-o",
        out.to_str().unwrap(),
    ]));
    let r3 = |x: &serde_json::Value| (x.as_f64().unwrap() * 1000.0).round() / 1000.0;
    let got: Vec<[f64; 2]> = vertices_of(&v)
        .iter()
        .map(|p| {
            [
                (p[0] * 1000.0).round() / 1000.0,
                (p[1] * 1000.0).round() / 1000.0,
            ]
        })
        .collect();
    assert_same_polygon(
        &got,
        &[
            [129.180, 0.0],
            [0.0, 31.003],
            [-129.180, 0.0],
            [0.0, -31.003],
        ],
        1e-9,
    );
    for m in ["wls", "qp"] {
        assert_eq!(
            (r3(&v["achieved"][m][0]), r3(&v["achieved"][m][1]).abs()),
            (129.180, 0.0),
            "{m}"
        );
    }
    let pi = &v["achieved"]["pseudoinverse"];
    assert_eq!((r3(&pi[0]), r3(&pi[1])), (72.564, 9.675));
    // The committed pictures are PNGs of the sizes the commands make.
    assert_eq!(
        png_summary(Path::new(&repo("docs/img/attainable_bluerov2_heavy.png"))).0,
        900
    );
    assert_eq!(
        png_summary(Path::new(&repo("docs/img/thrusters_bluerov2_heavy.png"))).0,
        1400
    );
}
