//! The report: Markdown with SVG figures drawn by plotters.

use crate::{eval::Evaluation, io::write_atomic, Error, Result};
use plotters::prelude::*;
use std::{fmt::Write as _, path::Path};

const COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

fn plot_err(e: impl std::fmt::Display) -> Error {
    Error::Usage(format!("plot: {e}"))
}

/// A line chart of named series over a shared x axis, written as SVG text.
fn line_chart(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(String, Vec<(f64, f64)>)],
) -> Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 360)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let points = series
            .iter()
            .flat_map(|(_, p)| p.iter())
            .filter(|(x, y)| x.is_finite() && y.is_finite());
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for &(x, y) in points {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        if !x0.is_finite() {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        let pad = ((y1 - y0) * 0.05).max(1e-9);
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1.max(x0 + 1e-9), (y0 - pad)..(y1 + pad))
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .draw()
            .map_err(plot_err)?;
        for (i, (name, pts)) in series.iter().enumerate() {
            let colour = COLOURS[i % COLOURS.len()];
            chart
                .draw_series(LineSeries::new(
                    pts.iter()
                        .copied()
                        .filter(|(x, y)| x.is_finite() && y.is_finite()),
                    colour.stroke_width(2),
                ))
                .map_err(plot_err)?
                .label(name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    Ok(svg)
}

/// A bar chart of named values, written as SVG text.
fn bar_chart(title: &str, y_label: &str, bars: &[(String, f64)]) -> Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 360)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let top = bars
            .iter()
            .map(|(_, v)| *v)
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max)
            .max(1e-9)
            * 1.1;
        let names: Vec<String> = bars.iter().map(|(n, _)| n.clone()).collect();
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..bars.len().max(1) as f64, 0.0..top)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(bars.len().max(1) * 2 + 1)
            .x_label_formatter(&|x| {
                let i = x.floor() as usize;
                if (x - x.floor() - 0.5).abs() < 0.25 {
                    names.get(i).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .y_desc(y_label)
            .draw()
            .map_err(plot_err)?;
        chart
            .draw_series(bars.iter().enumerate().map(|(i, (_, v))| {
                let colour = COLOURS[i % COLOURS.len()];
                let x = i as f64;
                Rectangle::new([(x + 0.15, 0.0), (x + 0.85, *v)], colour.filled())
            }))
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    Ok(svg)
}

/// Writes `report.md` and its SVG figures into `dir` (created if missing); returns the path of
/// the Markdown file.
///
/// # Errors
/// [`Error::Io`] or a plotting error.
pub fn write(eval: &Evaluation, dir: &Path, extra: &str) -> Result<std::path::PathBuf> {
    std::fs::create_dir_all(dir).map_err(crate::error::io(dir))?;
    let mut md = String::new();
    let _ = writeln!(md, "# tandem report: {}\n", eval.dataset);
    let _ = writeln!(
        md,
        "Figures measured on the `{}` test split (see the table's methods).\n",
        eval.dataset
    );
    let _ = writeln!(md, "```\n{}```\n", crate::eval::table(eval));
    if !extra.is_empty() {
        let _ = writeln!(md, "{extra}\n");
    }
    let mut figure = |name: &str, caption: &str, svg: String| -> Result<()> {
        write_atomic(&dir.join(name), svg.as_bytes())?;
        let _ = writeln!(md, "## {caption}\n\n![{caption}]({name})\n");
        Ok(())
    };
    let focus: Vec<&str> = [
        "mean",
        "fusion",
        "enkf",
        "ekf",
        "ip-task",
        "ip-joint",
        "kinematic",
    ]
    .into_iter()
    .filter(|m| eval.traces.contains_key(*m))
    .collect();
    if let Some(demo) = &eval.first_test {
        let t = demo.len().max(2) as f64 - 1.0;
        let over_time = |values: &[f64]| -> Vec<(f64, f64)> {
            values
                .iter()
                .enumerate()
                .map(|(k, v)| (k as f64 / t, *v))
                .collect()
        };
        // What the robot sees: every observed column of the demo.
        if let Some(config) = &eval.config {
            let observed: Vec<(String, Vec<(f64, f64)>)> = config
                .observed_columns()
                .iter()
                .filter_map(|c| Some((c.clone(), over_time(&demo.column(c)?))))
                .collect();
            if !observed.is_empty() {
                figure(
                    "observed.svg",
                    "The observed partner (first test demo), every observed column",
                    line_chart("observed", "fraction of the demo", "value", &observed)?,
                )?;
            }
        }
        // Per inferred space, its first dof: truth and every method that estimates it.
        for (joint, name, file) in [
            (false, "task", "task.svg"),
            (true, "joint", "trajectory.svg"),
        ] {
            let mut series = Vec::new();
            if let Some(truth) = crate::eval::first_truth(eval, joint) {
                series.push(("truth".to_string(), over_time(&truth)));
            } else {
                continue;
            }
            for m in &focus {
                let tr = &eval.traces[*m];
                let values = if joint { &tr.joint } else { &tr.task };
                if values.first().is_some_and(|v| !v.is_empty()) {
                    let first: Vec<f64> = values.iter().map(|v| v[0]).collect();
                    series.push((m.to_string(), over_time(&first)));
                }
            }
            figure(
                file,
                &format!("First {name} dof of the first test demo: truth and each method"),
                line_chart(
                    &format!("{name} space, first dof"),
                    "fraction of the demo",
                    "value",
                    &series,
                )?,
            )?;
        }

        let mut phase = Vec::new();
        for m in focus.iter().filter(|m| !eval.traces[**m].phase.is_empty()) {
            let tr = &eval.traces[*m];
            phase.push((
                format!("{m} phase"),
                tr.phase
                    .iter()
                    .enumerate()
                    .map(|(k, p)| (k as f64 / t, *p))
                    .collect(),
            ));
            if !tr.phase_sd.iter().all(|v| *v == 0.0) {
                phase.push((
                    format!("{m} ±2σ"),
                    tr.phase
                        .iter()
                        .zip(&tr.phase_sd)
                        .enumerate()
                        .map(|(k, (p, s))| (k as f64 / t, p + 2.0 * s))
                        .collect(),
                ));
            }
        }
        phase.push(("true phase".into(), vec![(0.0, 0.0), (1.0, 1.0)]));
        figure(
            "phase.svg",
            "Phase estimate and its spread over the first test demo",
            line_chart("phase", "fraction of the demo", "phase", &phase)?,
        )?;
    }
    let fraction: Vec<(String, Vec<(f64, f64)>)> = eval
        .error_by_fraction
        .iter()
        .filter(|(m, _)| focus.contains(&m.as_str()))
        .map(|(m, v)| {
            (
                m.clone(),
                v.iter()
                    .enumerate()
                    .map(|(i, e)| ((i as f64 + 0.5) / 10.0, *e))
                    .collect(),
            )
        })
        .collect();
    figure(
        "error-by-fraction.svg",
        "Command error (MAE per dof) against the fraction of the demo observed",
        line_chart(
            "error vs fraction observed",
            "fraction observed",
            "MAE",
            &fraction,
        )?,
    )?;
    let orders: Vec<(f64, f64)> = (1..=5)
        .filter_map(|o| {
            let key = format!("fusion-o{o}");
            let m = eval.methods.get(&key).or_else(|| {
                eval.methods
                    .get("fusion")
                    .filter(|_| !eval.methods.contains_key(&key))
            })?;
            Some((o as f64, m.joint_mae?))
        })
        .collect();
    if orders.len() > 1 {
        let mut s = vec![("fusion".to_string(), orders)];
        if let Some(k) = eval.methods.get("kinematic").and_then(|m| m.joint_mae) {
            s.push(("kinematic".into(), vec![(1.0, k), (5.0, k)]));
        }
        figure(
            "lmo-order.svg",
            "Joint MAE against the LMO order (paper Fig. 7)",
            line_chart("LMO order", "order o", "joint MAE", &s)?,
        )?;
    }
    let timing: Vec<String> = eval
        .methods
        .iter()
        .filter_map(|(m, f)| f.step_us.map(|t| format!("| {m} | {t:.2} |")))
        .collect();
    if !timing.is_empty() {
        let bars: Vec<(String, f64)> = eval
            .methods
            .iter()
            .filter_map(|(m, f)| Some((m.clone(), f.step_us?)))
            .collect();
        figure(
            "time.svg",
            "Time per step of each method (median, this machine; paper Fig. 9 and Table 5)",
            bar_chart("time per step", "µs", &bars)?,
        )?;
        let _ = writeln!(md, "| method | µs |\n|---|---|\n{}\n", timing.join("\n"));
    }
    let path = dir.join("report.md");
    write_atomic(&path, md.as_bytes())?;
    Ok(path)
}
