//! The report's figures read as they should: every series of a figure in its own colour, the
//! ±2σ band drawn with both bounds, one space (and its unit) per error axis, and no line hidden
//! under an identical one. The SVG text plotters writes is parsed: data lines are the
//! `<polyline>`s of width ≥ 1.5 or more than two points before the legend box (`opacity="0.8"`), legend labels the
//! `<text>`s inside it, paired in order with the legend's swatch lines.

use std::{collections::BTreeMap, path::Path, sync::OnceLock};
use tandem_host::{
    datasets::{generate_sized, DEFAULT_SEED},
    eval::{evaluate, Evaluation},
    Config,
};

/// One `<polyline>`: stroke colour, stroke width and points (SVG coordinates, y down).
#[derive(Debug, Clone, PartialEq)]
struct Line {
    stroke: String,
    width: f64,
    points: Vec<(f64, f64)>,
}

fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let start = tag.find(&key)? + key.len();
    let end = tag[start..].find('"')? + start;
    Some(&tag[start..end])
}

fn polylines(svg: &str) -> Vec<Line> {
    svg.split("<polyline")
        .skip(1)
        .map(|tag| {
            let tag = &tag[..tag.find("/>").unwrap_or(tag.len())];
            let points = attr(tag, "points")
                .unwrap_or("")
                .split_whitespace()
                .filter_map(|p| {
                    let (x, y) = p.split_once(',')?;
                    Some((x.parse().ok()?, y.parse().ok()?))
                })
                .collect();
            Line {
                stroke: attr(tag, "stroke").unwrap_or("").to_owned(),
                width: attr(tag, "stroke-width")
                    .and_then(|w| w.parse().ok())
                    .unwrap_or(1.0),
                points,
            }
        })
        .collect()
}

fn texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .map(|t| {
            let body = &t[t.find('>').map_or(0, |i| i + 1)..];
            body[..body.find("</text>").unwrap_or(body.len())]
                .trim()
                .to_owned()
        })
        .collect()
}

/// A figure: its data lines, its legend (label → swatch colour, in order) and its texts.
struct Figure {
    data: Vec<Line>,
    legend: Vec<(String, String)>,
    texts: Vec<String>,
    polygons: usize,
}

fn figure(dir: &Path, name: &str) -> Figure {
    let svg = std::fs::read_to_string(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    let (body, legend) = svg
        .split_once("opacity=\"0.8\"")
        .unwrap_or_else(|| panic!("{name}: no legend box"));
    // Axis ticks are black lines of two points; the truth is thin but has a point per sample.
    let data = polylines(body)
        .into_iter()
        .filter(|l| l.width >= 1.5 || l.points.len() > 2)
        .collect();
    let labels = texts(legend);
    let swatches = polylines(legend);
    assert_eq!(labels.len(), swatches.len(), "{name}: legend {labels:?}");
    Figure {
        data,
        legend: labels
            .into_iter()
            .zip(swatches.into_iter().map(|s| s.stroke))
            .collect(),
        texts: texts(&svg),
        polygons: body.matches("<polygon").count(),
    }
}

/// A reduced UR5 evaluation (8 demos) and its report in a fresh folder, made once for every
/// test (a debug-build evaluation takes a while).
fn ur5_report() -> &'static (Evaluation, tempfile::TempDir) {
    static REPORT: OnceLock<(Evaluation, tempfile::TempDir)> = OnceLock::new();
    REPORT.get_or_init(|| {
        let config = Config::built_in("ur5").unwrap();
        let data = generate_sized("ur5", DEFAULT_SEED, 8).unwrap();
        let eval = evaluate(&config, "ur5", &data.train, &data.test, false, &|_| {}).unwrap();
        let dir = tempfile::tempdir().unwrap();
        tandem_host::report::write(&eval, dir.path(), "").unwrap();
        (eval, dir)
    })
}

#[test]
fn every_series_of_a_figure_has_its_own_colour() {
    let (_, dir) = ur5_report();
    for name in [
        "observed.svg",
        "task.svg",
        "trajectory.svg",
        "phase.svg",
        "error-by-fraction.svg",
        "lmo-order.svg",
    ] {
        let f = figure(dir.path(), name);
        let mut by_colour: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
        for (label, colour) in &f.legend {
            by_colour.entry(colour).or_default().push(label);
        }
        for (colour, labels) in by_colour {
            assert_eq!(labels.len(), 1, "{name}: {labels:?} share {colour}");
        }
        // Each data line is in the colour of a legend entry.
        for line in &f.data {
            assert!(
                f.legend.iter().any(|(_, c)| *c == line.stroke),
                "{name}: a line in {} has no legend entry",
                line.stroke
            );
        }
    }
}

#[test]
fn the_phase_spread_is_a_band_with_both_bounds() {
    let (_, dir) = ur5_report();
    let f = figure(dir.path(), "phase.svg");
    let banded: Vec<&(String, String)> =
        f.legend.iter().filter(|(l, _)| l.contains("2σ")).collect();
    assert!(!banded.is_empty(), "no ±2σ entry: {:?}", f.legend);
    assert!(f.polygons >= banded.len(), "{} band polygons", f.polygons);
    for (label, colour) in banded {
        assert!(label.contains("±2σ band"), "{label}");
        // The mean and its two bounds, in the entry's colour.
        let lines: Vec<&Line> = f.data.iter().filter(|l| l.stroke == *colour).collect();
        assert_eq!(lines.len(), 3, "{label}: {} lines", lines.len());
        let at = |l: &Line, k: usize| l.points[k.min(l.points.len() - 1)].1;
        let mid = lines[0].points.len() / 2;
        let ys: Vec<f64> = lines.iter().map(|l| at(l, mid)).collect();
        // Drawn in order mean, upper, lower; SVG y grows downwards.
        assert!(
            ys[1] <= ys[0] && ys[0] <= ys[2] && ys[1] < ys[2],
            "{label}: mean, upper, lower at mid-demo y = {ys:?}"
        );
    }
}

/// The report weighs the paper's claims it can test against its own figures, each with a
/// verdict (the reader had been left to work them out from the table).
#[test]
fn the_report_tests_the_papers_claims() {
    let (eval, dir) = ur5_report();
    let report = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    let section = report
        .split_once("Against the paper")
        .map(|(_, rest)| rest.split("\n\n").nth(1).unwrap_or(""))
        .unwrap_or_else(|| panic!("no section in:\n{report}"));
    let joint = section
        .lines()
        .find(|l| l.starts_with("- fusion's joint MAE more than 33 % below the IP's"))
        .unwrap_or_else(|| panic!("{section}"));
    let cut = 1.0
        - eval.methods["fusion"].joint_mae.unwrap() / eval.methods["ip-joint"].joint_mae.unwrap();
    assert!(
        joint.ends_with(if cut > 0.33 {
            ": holds"
        } else {
            ": does not hold"
        }),
        "{joint} (cut {cut})"
    );
    for claim in [
        "the EnKF's joint MAE below the EKF's",
        "the EnKF step faster than the EKF's",
    ] {
        assert!(section.contains(claim), "`{claim}` not in:\n{section}");
    }
}

/// The per-sample figures name their column and unit on the y axis (they had read `value`).
#[test]
fn the_per_sample_figures_name_their_column_and_unit() {
    let (_, dir) = ur5_report();
    for (name, label) in [
        ("task.svg", "ee_x (m)"),
        ("trajectory.svg", "q1 (rad)"),
        ("observed.svg", "value (m)"),
    ] {
        let f = figure(dir.path(), name);
        assert!(
            f.texts.iter().any(|t| t == label),
            "{name}: no `{label}` among {:?}",
            f.texts
        );
    }
}

/// The report says what its figures were made from (config, seeds, E, LMO order, which demo
/// the per-sample figures show) and what the baselines' figures are (it had said only "the
/// `ur5` test split").
#[test]
fn the_report_says_how_its_figures_were_made() {
    let (eval, dir) = ur5_report();
    let report = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    let demo = &eval.first_test.as_ref().unwrap().name;
    for part in [
        "How these figures were made",
        "config `ur5`: filter seed 2023, scalar f32, ensemble 45, LMO order 2",
        &format!("show the first test demo (`{demo}`)"),
        "conditions its weights every 4 samples",
        "its time per step is the map's alone",
        "`mapped_joint_mae` in the JSON",
        "the ±2σ phase bands hold the true phase",
        // ur5's are far too narrow (0.67 at seed 2023): what widens them is named.
        "overconfident (`[filter] relaxation`, host/CONFIG.md, keeps the ensemble's bands from \
         narrowing as far)",
    ] {
        assert!(report.contains(part), "`{part}` not in:\n{report}");
    }
    // A share for the filters, none for the IP's point estimate of the phase.
    let cover = |m: &str| eval.methods[m].phase_band_coverage;
    assert!(cover("enkf").is_some_and(|c| (0.0..=1.0).contains(&c)));
    assert!(cover("ekf").is_some());
    assert_eq!(cover("ip-task"), None);
}

#[test]
fn an_error_axis_holds_one_space_and_names_its_unit() {
    let (eval, dir) = ur5_report();
    let report = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    for (name, joint, unit) in [
        ("error-by-fraction.svg", true, "rad"),
        ("error-by-fraction-task.svg", false, "m"),
    ] {
        assert!(report.contains(&format!("]({name})")), "{name} not linked");
        let f = figure(dir.path(), name);
        assert!(!f.legend.is_empty(), "{name}: no series");
        let space = if joint { "joint" } else { "task" };
        assert!(
            f.texts
                .iter()
                .any(|t| t.contains(space) && t.contains(&format!("({unit})"))),
            "{name}: no axis label naming {space} and ({unit}): {:?}",
            f.texts
        );
        for (label, _) in &f.legend {
            for method in label.split([' ', '=', '≈']).filter(|m| !m.is_empty()) {
                let trace = &eval.traces[method];
                assert_eq!(
                    !trace.joint.is_empty(),
                    joint,
                    "{name}: {method} commands the other space"
                );
            }
        }
    }
}

#[test]
fn identical_lines_are_drawn_once_and_named_together() {
    let (_, dir) = ur5_report();
    for name in [
        "task.svg",
        "trajectory.svg",
        "phase.svg",
        "error-by-fraction.svg",
    ] {
        let f = figure(dir.path(), name);
        for (i, a) in f.data.iter().enumerate() {
            for b in &f.data[i + 1..] {
                assert!(
                    a.points != b.points || a.points.len() < 3,
                    "{name}: a {} line hides under an identical {} line",
                    a.stroke,
                    b.stroke
                );
            }
        }
    }
    // On UR5 the kinematic map's task estimate is the EnKF's.
    let f = figure(dir.path(), "task.svg");
    assert!(
        f.legend
            .iter()
            .any(|(l, _)| l.contains("kinematic") && (l.contains(" = ") || l.contains(" ≈ "))),
        "{:?}",
        f.legend
    );
    // The truth is drawn last, on top of the methods, in black.
    let truth = f.legend.iter().find(|(l, _)| l == "truth").unwrap();
    assert_eq!(truth.1, "#000000");
    assert_eq!(f.data.last().unwrap().stroke, "#000000");
}

#[test]
fn a_report_written_again_leaves_no_figure_of_the_report_before() {
    let dir = tempfile::tempdir().unwrap();
    for stale in ["lmo-order.svg", "trajectory.svg", "report.md"] {
        std::fs::write(dir.path().join(stale), "<svg></svg>").unwrap();
    }
    std::fs::write(dir.path().join("notes.svg"), "mine").unwrap();
    // An evaluation with nothing to draw: the report is its Markdown alone.
    let eval = Evaluation {
        dataset: "nothing".into(),
        methods: BTreeMap::new(),
        traces: BTreeMap::new(),
        error_by_fraction: BTreeMap::new(),
        first_test: None,
        config: None,
        skipped: BTreeMap::new(),
        filter_seeds: None,
    };
    tandem_host::report::write(&eval, dir.path(), "").unwrap();
    let mut left: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(left, ["notes.svg", "report.md"]);
    assert_eq!(
        std::fs::read_to_string(dir.path().join("notes.svg")).unwrap(),
        "mine"
    );
    // The table says how its MAE and RMSE are defined (a task MAE above its RMSE had read as
    // a bug).
    let report = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    assert!(
        report.contains("(task MAE sums the axes' absolute errors, eq. 35; joint MAE averages"),
        "{report}"
    );
}
