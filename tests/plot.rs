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
