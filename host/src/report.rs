//! The report: Markdown with SVG figures drawn by plotters.
//!
//! In a figure every series has its own colour; the truth is black, thin and drawn last, on top.
//! Series whose lines would be drawn on the same pixels are drawn once and named together
//! (`enkf = fusion`: the same values; `a ≈ b`: within a pixel of each other at the figure's
//! scale), so that no line hides another.

use crate::{datasets, eval::Evaluation, io::write_atomic, Config, Error, Result};
use plotters::prelude::*;
use std::{
    fmt::Write as _,
    path::{Path, PathBuf},
};
use tandem_core::Role;

/// The methods the figures show, the key ones first: lines are drawn from the last of these to
/// the first, so the key methods lie on top.
const FOCUS: [&str; 7] = [
    "fusion",
    "enkf",
    "ekf",
    "ip-task",
    "ip-joint",
    "kinematic",
    "mean",
];

/// Every file [`write()`] may write. Those of them it does not write in a run are removed, so
/// that a folder written before holds no figure the new `report.md` does not show.
pub const FILES: [&str; 9] = [
    "report.md",
    "observed.svg",
    "task.svg",
    "trajectory.svg",
    "phase.svg",
    "error-by-fraction.svg",
    "error-by-fraction-task.svg",
    "lmo-order.svg",
    "time.svg",
];

/// Colours of a figure's series, the truth aside (it is black); a figure with more series
/// spreads its colours evenly around the hue circle instead.
const COLOURS: [RGBColor; 12] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
    RGBColor(0, 0, 128),
    RGBColor(128, 0, 0),
];

/// Height of the plotting area in pixels, about: the scale at which two lines coincide.
const PLOT_HEIGHT_PX: f64 = 280.0;

/// Each method's own colour, the same in every figure (they had gone by a series' place in its
/// figure, so that `ekf` was red in one and orange in the next).
const METHOD_COLOURS: [(&str, usize); 12] = [
    ("fusion", 0),
    ("ip-task", 1),
    ("enkf", 2),
    ("ekf", 3),
    ("ip-joint", 4),
    ("kinematic", 5),
    ("fusion-o1", 6),
    ("mean", 7),
    ("fusion-o3", 8),
    ("fusion-o4", 9),
    ("fusion-o5", 10),
    ("fusion-o2", 11),
];

/// A phase band that holds the truth on fewer of the samples than this is far too narrow: the
/// report then names what widens the ensemble's bands (a calibrated one holds 0.95).
const NARROW_BAND: f64 = 0.8;
/// The LMO-order figure's line of the LMO map alone, and its colour (no method's).
const LMO_MAP_LINE: &str = "LMO map alone (ξ^J*, eq. 33)";
const LMO_MAP_COLOUR: RGBColor = RGBColor(0, 128, 128);

/// The colour of a series drawing `names`: that of its key method (the first of [`FOCUS`] among
/// them, the line drawn on top: `enkf ≈ fusion` is fusion's colour), else the first method's
/// own, else the `i`-th of `n` distinct colours (columns, in the observed figure).
fn series_colour(names: &[String], i: usize, n: usize) -> RGBColor {
    if names.iter().any(|n| n == LMO_MAP_LINE) {
        return LMO_MAP_COLOUR;
    }
    let key = FOCUS
        .iter()
        .find(|m| names.iter().any(|n| n == *m))
        .map(|m| m.to_string());
    key.iter()
        .chain(names)
        .find_map(|name| METHOD_COLOURS.iter().find(|(m, _)| m == name))
        .and_then(|&(_, k)| COLOURS.get(k).copied())
        .unwrap_or_else(|| colour(i, n))
}

/// The `i`-th of `n` distinct colours.
fn colour(i: usize, n: usize) -> RGBColor {
    if n <= COLOURS.len() {
        return COLOURS[i];
    }
    let (r, g, b) = HSLColor(i as f64 / n as f64, 0.7, 0.45).rgb();
    RGBColor(r, g, b)
}

fn plot_err(path: &Path) -> impl Fn(&dyn std::fmt::Display) -> Error + '_ {
    move |e| Error::Plot {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// A point of a line: x, y in the figure's units.
type Point = (f64, f64);

/// One line of a figure.
#[derive(Clone, Debug)]
struct Series {
    /// The methods (or columns) drawn by this line: more than one when their lines coincide.
    names: Vec<String>,
    /// Said after the names in the legend (` phase`).
    suffix: String,
    points: Vec<(f64, f64)>,
    /// The lower and upper bound at each point, drawn as a band about the line.
    band: Option<Vec<(f64, f64)>>,
    /// The truth: black, thin, on top.
    truth: bool,
    /// Whether the coinciding lines of `names` are the same values (`=`), not only close (`≈`).
    exact: bool,
}

impl Series {
    fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            names: vec![name.into()],
            suffix: String::new(),
            points,
            band: None,
            truth: false,
            exact: true,
        }
    }

    fn truth(points: Vec<(f64, f64)>) -> Self {
        Self {
            truth: true,
            ..Self::new("truth", points)
        }
    }

    fn label(&self) -> String {
        let join = if self.exact { " = " } else { " ≈ " };
        format!("{}{}", self.names.join(join), self.suffix)
    }

    /// The values drawn, bounds included: what must coincide for two series to be one line.
    fn values(&self) -> impl Iterator<Item = f64> + '_ {
        let band = self.band.iter().flatten().flat_map(|(lo, hi)| [*lo, *hi]);
        self.points.iter().flat_map(|(x, y)| [*x, *y]).chain(band)
    }
}

/// Merges series that would be drawn on the same pixels (within `tol` everywhere, with the
/// same band or none) into one, keeping the first's place.
fn merge_coinciding(series: Vec<Series>, tol: f64) -> Vec<Series> {
    let mut out: Vec<Series> = Vec::new();
    for s in series {
        let same = out.iter_mut().find(|o| {
            o.truth == s.truth
                && o.suffix == s.suffix
                && o.points.len() == s.points.len()
                && o.band.as_ref().map(Vec::len) == s.band.as_ref().map(Vec::len)
                && o.values()
                    .zip(s.values())
                    .all(|(a, b)| a.to_bits() == b.to_bits() || (a - b).abs() <= tol)
        });
        match same {
            Some(o) => {
                let exact = o
                    .values()
                    .zip(s.values())
                    .all(|(a, b)| a.to_bits() == b.to_bits());
                o.exact &= exact;
                o.names.extend(s.names);
            }
            None => out.push(s),
        }
    }
    out
}

/// Decimals for the y ticks of a span: enough for plotters' own step, which can be as fine as a
/// tenth of the span (0.005 for 0.055); one digit more than needed at worst, never one short.
fn tick_decimals(span: f64) -> usize {
    let step = span / 10.0;
    if !(step.is_finite() && step > 0.0) {
        return 1;
    }
    (-step.log10().floor()).clamp(1.0, 12.0) as usize
}

/// A tick label: `decimals` digits after the point, zero never signed (plotters had printed
/// `-0.0` for a tick at a rounding below zero).
fn tick(v: f64, decimals: usize) -> String {
    let text = format!("{v:.decimals$}");
    if text.starts_with('-') && text[1..].chars().all(|c| c == '0' || c == '.') {
        text[1..].to_string()
    } else {
        text
    }
}

/// The corner of the plot whose legend box would cover the fewest of the series' points (and
/// bands), for `labels` legend rows on a plot of x in `xs` and y in `ys`: the legend is drawn
/// over the lines, and in the upper right by default it had hidden the methods' lines where
/// they end. Ties keep the upper right.
fn legend_corner(series: &[Series], xs: (f64, f64), ys: (f64, f64)) -> SeriesLabelPosition {
    const PLOT_WIDTH_PX: f64 = 640.0;
    // The legend's size as plotters draws it: a row of about 20 px per series and about 7 px
    // per character of its longest label, 30 px of swatch and margin.
    let longest = series
        .iter()
        .map(|s| s.label().chars().count())
        .max()
        .unwrap_or(0);
    let w = ((longest as f64 * 7.0 + 40.0) / PLOT_WIDTH_PX).min(1.0);
    let h = ((series.len() as f64 * 20.0 + 10.0) / PLOT_HEIGHT_PX).min(1.0);
    let (span_x, span_y) = ((xs.1 - xs.0).max(1e-12), (ys.1 - ys.0).max(1e-12));
    let covered = |right: bool, upper: bool| {
        let inside = |&(x, y): &(f64, f64)| {
            let (u, v) = ((x - xs.0) / span_x, (y - ys.0) / span_y);
            let across = if right { u >= 1.0 - w } else { u <= w };
            let up = if upper { v >= 1.0 - h } else { v <= h };
            across && up
        };
        series
            .iter()
            .map(|s| {
                let band = s.band.iter().flatten().zip(&s.points);
                let bounds = band.flat_map(|((lo, hi), (x, _))| [(*x, *lo), (*x, *hi)]);
                s.points
                    .iter()
                    .copied()
                    .chain(bounds)
                    .filter(inside)
                    .count()
            })
            .sum::<usize>()
    };
    [
        (SeriesLabelPosition::UpperRight, true, true),
        (SeriesLabelPosition::UpperLeft, false, true),
        (SeriesLabelPosition::LowerRight, true, false),
        (SeriesLabelPosition::LowerLeft, false, false),
    ]
    .into_iter()
    .min_by_key(|&(_, right, upper)| covered(right, upper))
    .map_or(SeriesLabelPosition::UpperRight, |(corner, _, _)| corner)
}

/// A line chart of named series over a shared x axis, written as SVG text; `path` names the
/// figure in errors.
fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: Vec<Series>,
) -> Result<String> {
    let err = plot_err(path);
    let finite = |(x, y): &(f64, f64)| x.is_finite() && y.is_finite();
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for s in &series {
        let bounds = s.band.iter().flatten().copied();
        let ys = s.points.iter().filter(|p| finite(p)).map(|p| p.1);
        for (x, _) in s.points.iter().filter(|p| finite(p)) {
            x0 = x0.min(*x);
            x1 = x1.max(*x);
        }
        for y in ys
            .chain(bounds.flat_map(|(lo, hi)| [lo, hi]))
            .filter(|y| y.is_finite())
        {
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if !x0.is_finite() || !y0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let pad = ((y1 - y0) * 0.05).max(1e-9);
    // Within a pixel: half a pixel had left enkf and fusion (1 px apart at most, 0.15 px on
    // average) as two lines, the one hidden under the other.
    let series = merge_coinciding(series, (y1 - y0 + 2.0 * pad) / PLOT_HEIGHT_PX);
    // The truth last, on top.
    let (truth, methods): (Vec<Series>, Vec<Series>) = series.into_iter().partition(|s| s.truth);
    let n = methods.len();
    let drawn: Vec<Series> = methods.iter().chain(&truth).cloned().collect();
    let corner = legend_corner(&drawn, (x0, x1), (y0 - pad, y1 + pad));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 360)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1.max(x0 + 1e-9), (y0 - pad)..(y1 + pad))
            .map_err(|e| err(&e))?;
        let decimals = tick_decimals(y1 - y0 + 2.0 * pad);
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .y_label_formatter(&|v| tick(*v, decimals))
            .draw()
            .map_err(|e| err(&e))?;
        let styled = methods
            .iter()
            .enumerate()
            .map(|(i, s)| (s, series_colour(&s.names, i, n), 2))
            .chain(truth.iter().map(|s| (s, BLACK, 1)));
        for (s, c, width) in styled {
            let pts: Vec<(f64, f64)> = s.points.iter().copied().filter(finite).collect();
            let mut banded = false;
            if let Some(band) = &s.band {
                let (lower, upper): (Vec<Point>, Vec<Point>) = s
                    .points
                    .iter()
                    .zip(band)
                    .map(|((x, _), (lo, hi))| ((*x, *lo), (*x, *hi)))
                    .filter(|(l, u)| finite(l) && finite(u))
                    .unzip();
                let outline: Vec<(f64, f64)> =
                    upper.iter().chain(lower.iter().rev()).copied().collect();
                chart
                    .draw_series(std::iter::once(Polygon::new(outline, c.mix(0.15).filled())))
                    .map_err(|e| err(&e))?;
                chart
                    .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                    .map_err(|e| err(&e))?;
                // The bounds thin and light: at the estimate's width they had read as three
                // lines per method.
                for bound in [upper, lower] {
                    chart
                        .draw_series(LineSeries::new(bound, c.mix(0.45).stroke_width(1)))
                        .map_err(|e| err(&e))?;
                }
                banded = true;
            }
            let drawn = if banded {
                chart
                    .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
                    .map_err(|e| err(&e))?
            } else {
                chart
                    .draw_series(LineSeries::new(pts, c.stroke_width(width)))
                    .map_err(|e| err(&e))?
            };
            drawn.label(s.label()).legend(move |(x, y)| {
                let swatch = EmptyElement::at((x, y))
                    + PathElement::new(vec![(0, 0), (16, 0)], c.stroke_width(width));
                if banded {
                    swatch + Rectangle::new([(0, -5), (16, 5)], c.mix(0.15).filled())
                } else {
                    swatch + Rectangle::new([(0, 0), (0, 0)], TRANSPARENT.filled())
                }
            });
        }
        chart
            .configure_series_labels()
            .position(corner)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    Ok(svg)
}

/// A bar chart of named values, written as SVG text; `path` names the figure in errors.
fn bar_chart(path: &Path, title: &str, y_label: &str, bars: &[(String, f64)]) -> Result<String> {
    let err = plot_err(path);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 360)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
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
            .map_err(|e| err(&e))?;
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
            .map_err(|e| err(&e))?;
        chart
            .draw_series(bars.iter().enumerate().map(|(i, (name, v))| {
                let x = i as f64;
                Rectangle::new(
                    [(x + 0.15, 0.0), (x + 0.85, *v)],
                    series_colour(std::slice::from_ref(name), i, bars.len()).filled(),
                )
            }))
            .map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    Ok(svg)
}

/// The unit of the columns of every space of `role`, for an axis label: `rad`, `m and rad`, or
/// `units of y` where the data do not say.
fn space_unit(config: &Config, role: Role) -> String {
    let columns: Vec<&str> = config
        .spaces
        .iter()
        .zip(config.roles())
        .filter(|(_, r)| *r == role)
        .flat_map(|(s, _)| s.columns.iter().map(String::as_str))
        .collect();
    let mut units: Vec<&str> = Vec::new();
    for c in &columns {
        match config.dataset.as_deref().and_then(|d| datasets::unit(d, c)) {
            Some(u) if !units.contains(&u) => units.push(u),
            Some(_) => {}
            None => {
                let named = match columns.as_slice() {
                    [one] => one.to_string(),
                    [first, .., last] => format!("{first}…{last}"),
                    [] => "the data".to_string(),
                };
                return format!("units of {named}");
            }
        }
    }
    units.sort_unstable_by(|a, b| b.cmp(a));
    units.join(" and ")
}

/// The y label of a figure of one column of a `role` space's first column: `q1 (rad)`, or
/// `ee_x (units of ee_x)` where the dataset does not say (they had read `value`).
fn first_column_label(config: &Config, role: Role) -> Option<String> {
    let column = config
        .spaces
        .iter()
        .zip(config.roles())
        .find(|(_, r)| *r == role)
        .and_then(|(s, _)| s.columns.first())?;
    let unit = config
        .dataset
        .as_deref()
        .and_then(|d| datasets::unit(d, column))
        .map_or_else(|| format!("units of {column}"), str::to_string);
    Some(format!("{column} ({unit})"))
}

/// `text` as Markdown shows it: the punctuation that Markdown reads (a tag's `<`, a table's `|`,
/// a link's `]`, emphasis) escaped with `\`, so that a column named `y<1>|z` reads as named.
fn markdown_text(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        if matches!(
            c,
            '\\' | '`' | '*' | '_' | '[' | ']' | '<' | '>' | '|' | '#' | '!'
        ) {
            out.push('\\');
        }
        out.push(c);
    }
    out
}

/// Checks before a long run that `dir` can take the report: a folder that takes new files, or
/// not there yet under one ([`crate::io::check_out_folder`]).
///
/// # Errors
/// [`Error::Output`] when `dir` is a file (or anything else that is not a folder), or it or
/// the folder it would be made in cannot take files.
pub fn check_dir(dir: &Path) -> Result<()> {
    crate::io::check_out_folder(dir, "the report")?;
    // Found here, not after the evaluation with half the figures written.
    for name in FILES {
        let path = dir.join(name);
        if path.is_dir() {
            return Err(Error::Output {
                path,
                message: "is a folder: the report writes (or removes) a file of that name; \
                          move it, or give another --report"
                    .into(),
            });
        }
    }
    Ok(())
}

/// What the report's figures were made from, and what the baselines' figures are: for a reader
/// who wants to reproduce them or to weigh a margin over a baseline.
fn setup(eval: &Evaluation) -> String {
    let mut s = String::from("How these figures were made:\n\n");
    if let Some(c) = &eval.config {
        let _ = writeln!(
            s,
            "- config `{}`: filter seed {}, scalar {}, ensemble {}, LMO {}; the table \
             averages over every test demo, the figures of one sample after another show the \
             first test demo{}",
            markdown_text(&c.name),
            c.seed,
            c.scalar,
            c.ensemble
                .map_or("one member per training demo".to_string(), |e| e
                    .to_string()),
            c.lmo
                .as_ref()
                .map_or("none".to_string(), |l| format!("order {}", l.order)),
            eval.first_test.as_ref().map_or(String::new(), |d| format!(
                " (`{}`)",
                markdown_text(&d.name)
            ))
        );
    }
    let has = |m: &str| eval.methods.contains_key(m);
    let ips: Vec<String> = ["ip-task", "ip-joint"]
        .into_iter()
        .filter(|m| has(m))
        .map(|m| format!("`{m}`"))
        .collect();
    if !ips.is_empty() {
        let _ = writeln!(
            s,
            "- {}: the interaction-primitive baseline conditions its \
             weights every {} samples (its phase every sample); where its phase estimate \
             stays at 0 (the phase figure), its margin to the filters is that of a failed \
             phase estimate",
            ips.join(", "),
            crate::eval::IP_STRIDE
        );
    }
    if has("kinematic") {
        let _ = writeln!(
            s,
            "- `kinematic`: the EnKF's task estimate mapped through the arm's Jacobian (its \
             position rows), starting from the EnKF's first joint estimate; its time per step \
             is the map's alone, not the EnKF's that feeds it"
        );
    }
    let coverage: Vec<String> = eval
        .methods
        .iter()
        .filter_map(|(m, f)| Some(format!("{m} {:.0} %", 100.0 * f.phase_band_coverage?)))
        .collect();
    if !coverage.is_empty() {
        // The ensemble's own bands, when they are far too narrow: what widens them.
        let narrow = ["enkf", "fusion"].iter().any(|m| {
            eval.methods
                .get(*m)
                .and_then(|f| f.phase_band_coverage)
                .is_some_and(|c| c < NARROW_BAND)
        });
        let relaxation = if !narrow {
            ""
        } else if eval
            .config
            .as_ref()
            .is_some_and(|c| c.filter.relaxation > 0.0)
        {
            " (this config's `[filter] relaxation` is not enough for it)"
        } else {
            " (`[filter] relaxation`, host/CONFIG.md, keeps the ensemble's bands from narrowing \
             as far)"
        };
        let _ = writeln!(
            s,
            "- the ±2σ phase bands hold the true phase k/(T−1) on {} of the test samples, \
             where a calibrated Gaussian's would hold 95 %: below that, the band is \
             overconfident{relaxation}",
            coverage.join(", ")
        );
    }
    if has("fusion") {
        let _ = writeln!(
            s,
            "- `fusion` weighs the LMO map (`mapped_joint_mae` in the JSON) against the EnKF's \
             joint estimate by their variances: where the map's variance is large the fused \
             command is the EnKF's (the LMO-order figure draws both)"
        );
    }
    let per_demo: Vec<&str> = ["ip-task", "ip-joint", "kinematic"]
        .into_iter()
        .filter(|m| has(m))
        .collect();
    let _ = writeln!(
        s,
        "- time per step: the median over every test step{}\n",
        if per_demo.is_empty() {
            String::new()
        } else {
            format!(
                "; for {} each step is its demo's mean (timed a demo at a time)",
                per_demo.join(", ")
            )
        }
    );
    s
}

/// The fusion run of LMO order `o`: `fusion-o{o}`, or else `fusion` itself where that is the
/// config's own order (the sweep runs the other orders only) or no config says its order.
fn order_figures(eval: &Evaluation, o: u8) -> Option<&crate::eval::Figures> {
    let key = format!("fusion-o{o}");
    eval.methods.get(&key).or_else(|| {
        let own = eval
            .config
            .as_ref()
            .and_then(|c| c.lmo.as_ref())
            .is_none_or(|l| l.order == o);
        own.then(|| eval.methods.get("fusion")).flatten()
    })
}

/// Whether the evaluation ran the fusion (a config with an LMO).
fn has_fusion(eval: &Evaluation) -> bool {
    eval.methods.contains_key("fusion")
}

/// The paper's claims this evaluation can test, each with the figure measured here and whether
/// it holds on these data: a reader should not have to work them out from the table.
fn against_the_paper(eval: &Evaluation) -> String {
    let get =
        |m: &str, f: fn(&crate::eval::Figures) -> Option<f64>| eval.methods.get(m).and_then(f);
    let verdict = |holds: bool| if holds { "holds" } else { "does not hold" };
    // With `--filter-seeds`: the claim's figure at every seed (`shown` of the two methods'
    // values there), its range, and at how many seeds the claim's own test `holds`.
    let over_seeds = |a: &str,
                      b: &str,
                      key: &str,
                      shown: &dyn Fn(f64, f64) -> f64,
                      holds: &dyn Fn(f64, f64) -> bool,
                      unit: &str| {
        let spread = eval.filter_seeds.as_ref()?;
        let values = |m: &str| Some(&spread.methods.get(m)?.get(key)?.values);
        let (xs, ys) = (values(a)?, values(b)?);
        let pairs: Vec<(f64, f64)> = xs.iter().copied().zip(ys.iter().copied()).collect();
        let range = crate::eval::Range::of(pairs.iter().map(|&(x, y)| shown(x, y)).collect());
        let n = pairs.iter().filter(|&&(x, y)| holds(x, y)).count();
        Some(format!(
            "; at the spread table's {} filter seeds {:.1} to {:.1}{unit}, holding at {n} of \
             them (the verdict is the config's seed's)",
            pairs.len(),
            range.min,
            range.max
        ))
    };
    let mut lines = Vec::new();
    // Abstract and §7: fusion's error over the single-space IP's, more than 33 % lower.
    for (space, ip, key, f) in [
        (
            "joint",
            "ip-joint",
            "joint_mae",
            (|f: &crate::eval::Figures| f.joint_mae) as fn(&_) -> _,
        ),
        ("task", "ip-task", "task_mae", |f: &crate::eval::Figures| {
            f.task_mae
        }),
    ] {
        if let (Some(ours), Some(theirs)) = (get("fusion", f), get(ip, f)) {
            // The claim, once for the config's seed and for every seed of the spread.
            let cut = |o: f64, t: f64| 1.0 - o / t;
            let holds = |o: f64, t: f64| cut(o, t) > 0.33;
            let percent = |o: f64, t: f64| 100.0 * cut(o, t);
            let seeds = over_seeds("fusion", ip, key, &percent, &holds, " % below");
            lines.push(format!(
                "- fusion's {space} MAE more than 33 % below the IP's (abstract, §7): {:.1} % \
                 below ({ours:.4} against {theirs:.4}){}: {}",
                percent(ours, theirs),
                seeds.unwrap_or_default(),
                verdict(holds(ours, theirs))
            ));
        }
    }
    // §6.3: the EnKF better than the EKF, the two overall similar (in the command's space). Like
    // with like: the EKF commands its fused estimate where there is an LMO, so the EnKF's is
    // `fusion`'s then.
    let ours = if has_fusion(eval) { "fusion" } else { "enkf" };
    let both = |f: fn(&crate::eval::Figures) -> Option<f64>| get(ours, f).zip(get("ekf", f));
    let command = both(|f| f.joint_mae)
        .map(|p| ("joint", p))
        .or_else(|| both(|f| f.task_mae).map(|p| ("task", p)));
    if let Some((space, (enkf, ekf))) = command {
        let below = |a: f64, b: f64| a < b;
        let seeds = over_seeds(
            ours,
            "ekf",
            &format!("{space}_mae"),
            &|a, b| 100.0 * (a / b - 1.0),
            &below,
            " % above the EKF's (negative: below)",
        );
        lines.push(format!(
            "- the EnKF's {space} MAE below the EKF's (§6.3; `{ours}` against `ekf`, both \
             commanding {}): {enkf:.4} against {ekf:.4}{}: {}",
            if ours == "fusion" {
                "the fused estimate"
            } else {
                "their own estimate"
            },
            seeds.unwrap_or_default(),
            verdict(below(enkf, ekf))
        ));
    }
    // §6.2, with the LMO map itself (the paper maps through an EKF): order 2 about 20 % above
    // the kinematic map, and 33 % below order 1.
    let mapped = |o: u8| order_figures(eval, o).and_then(|f| f.mapped_joint_mae);
    if let (Some(o2), Some(kin)) = (mapped(2), get("kinematic", |f| f.joint_mae)) {
        lines.push(format!(
            "- the order-2 LMO map's joint MAE close to the kinematic map's, 20 % above it \
             (§6.2, through an EKF): {o2:.4} against {kin:.4}, {:+.0} %: {}",
            100.0 * (o2 / kin - 1.0),
            if (o2 / kin - 1.0).abs() <= 0.5 {
                "holds (within 50 %)"
            } else {
                "does not hold (not within 50 %)"
            }
        ));
    }
    if let (Some(o1), Some(o2)) = (mapped(1), mapped(2)) {
        let cut = 1.0 - o2 / o1;
        lines.push(format!(
            "- order 2's LMO map 33 % below order 1's in joint MAE (§6.2): {:.1} % below \
             ({o2:.4} against {o1:.4}): {}",
            100.0 * cut,
            verdict(cut >= 0.33)
        ));
    }
    // Table 5: the EnKF step 54.87 % faster than the EKF's.
    if let (Some(enkf), Some(ekf)) = (get("enkf", |f| f.step_us), get("ekf", |f| f.step_us)) {
        lines.push(format!(
            "- the EnKF step faster than the EKF's, by 54.87 % in the paper (Table 5): {:.1}× \
             faster here ({enkf:.2} against {ekf:.2} µs): {}",
            ekf / enkf,
            verdict(enkf < ekf)
        ));
    }
    if lines.is_empty() {
        return String::new();
    }
    format!(
        "Against the paper (Li et al. 2023), on these data:\n\n{}\n",
        lines.join("\n")
    )
}

/// Writes `report.md` and its SVG figures into `dir` (created if missing); returns the path of
/// the Markdown file. The files of [`FILES`] this run does not write are removed from `dir`,
/// and no other file is touched.
///
/// # Errors
/// [`Error::Output`] when `dir` is not a folder, [`Error::Io`], or [`Error::Plot`].
pub fn write(eval: &Evaluation, dir: &Path, extra: &str) -> Result<PathBuf> {
    check_dir(dir)?;
    std::fs::create_dir_all(dir).map_err(crate::error::io(dir))?;
    let mut md = String::new();
    let _ = writeln!(md, "# tandem report: {}\n", markdown_text(&eval.dataset));
    let _ = writeln!(
        md,
        "Figures measured on the `{}` test split (see the table's methods).\n",
        eval.dataset
    );
    let _ = writeln!(md, "```\n{}```\n", crate::eval::table(eval));
    let _ = writeln!(md, "{}", setup(eval));
    let _ = writeln!(md, "{}", against_the_paper(eval));
    if !extra.is_empty() {
        let _ = writeln!(md, "{extra}\n");
    }
    let _ = writeln!(
        md,
        "In a figure's legend `a = b` names methods whose lines are the same values, drawn \
         once; `a ≈ b` lines within a pixel of each other. The truth is the thin black \
         line. A ±2σ band is drawn as a light fill with thin edges about its estimate.\n"
    );
    let mut written: Vec<&str> = vec!["report.md"];
    let mut figure =
        |name: &'static str, caption: &str, draw: &dyn Fn(&Path) -> Result<String>| -> Result<()> {
            let path = dir.join(name);
            write_atomic(&path, draw(&path)?.as_bytes())?;
            written.push(name);
            let caption = markdown_text(caption);
            let _ = writeln!(md, "## {caption}\n\n![{caption}]({name})\n");
            Ok(())
        };
    // Drawn from the last to the first: the key methods on top.
    let focus: Vec<&str> = FOCUS
        .into_iter()
        .rev()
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
            let observed: Vec<Series> = config
                .observed_columns()
                .iter()
                .filter_map(|c| Some(Series::new(c.clone(), over_time(&demo.column(c)?))))
                .collect();
            if !observed.is_empty() {
                figure(
                    "observed.svg",
                    "The observed partner (first test demo), every observed column",
                    &|p| {
                        line_chart(
                            p,
                            "observed",
                            "fraction of the demo",
                            &format!("value ({})", space_unit(config, Role::Observed)),
                            observed.clone(),
                        )
                    },
                )?;
            }
        }
        // Per inferred space, its first dof: truth and every method that estimates it.
        for (joint, name, file) in [
            (false, "task", "task.svg"),
            (true, "joint", "trajectory.svg"),
        ] {
            let Some(truth) = crate::eval::first_truth(eval, joint) else {
                continue;
            };
            let mut series = Vec::new();
            for m in &focus {
                let tr = &eval.traces[*m];
                let values = if joint { &tr.joint } else { &tr.task };
                if values.first().is_some_and(|v| !v.is_empty()) {
                    let first: Vec<f64> = values.iter().map(|v| v[0]).collect();
                    series.push(Series::new(*m, over_time(&first)));
                }
            }
            series.push(Series::truth(over_time(&truth)));
            let role = if joint { Role::Joint } else { Role::Task };
            let y_label = eval
                .config
                .as_ref()
                .and_then(|c| first_column_label(c, role))
                .unwrap_or_else(|| "value".into());
            figure(
                file,
                &format!("First {name} dof of the first test demo: truth and each method"),
                &|p| {
                    line_chart(
                        p,
                        &format!("{name} space, first dof"),
                        "fraction of the demo",
                        &y_label,
                        series.clone(),
                    )
                },
            )?;
        }

        let mut phase = Vec::new();
        for m in focus.iter().filter(|m| !eval.traces[**m].phase.is_empty()) {
            let tr = &eval.traces[*m];
            let mut s = Series::new(*m, over_time(&tr.phase));
            s.suffix = " phase".into();
            if tr.phase_sd.len() == tr.phase.len() && !tr.phase_sd.iter().all(|v| *v == 0.0) {
                s.suffix = " phase, ±2σ band".into();
                s.band = Some(
                    tr.phase
                        .iter()
                        .zip(&tr.phase_sd)
                        .map(|(p, sd)| (p - 2.0 * sd, p + 2.0 * sd))
                        .collect(),
                );
            }
            phase.push(s);
        }
        let truth: Vec<f64> = (0..demo.len()).map(|k| k as f64 / t).collect();
        phase.push(Series {
            names: vec!["true phase".into()],
            ..Series::truth(over_time(&truth))
        });
        figure(
            "phase.svg",
            "Phase estimate and its ±2σ band over the first test demo",
            &|p| line_chart(p, "phase", "fraction of the demo", "phase", phase.clone()),
        )?;
    }
    // A method's command is its joint estimate, else its task estimate: one figure per space,
    // so that one axis never holds two spaces' errors.
    for (role, name, file) in [
        (Role::Joint, "joint", "error-by-fraction.svg"),
        (Role::Task, "task", "error-by-fraction-task.svg"),
    ] {
        let fraction: Vec<Series> = focus
            .iter()
            .filter(|m| eval.traces[**m].joint.is_empty() == (role == Role::Task))
            .filter_map(|m| {
                let v = eval.error_by_fraction.get(*m)?;
                let points = v
                    .iter()
                    .enumerate()
                    .map(|(i, e)| ((i as f64 + 0.5) / 10.0, *e))
                    .collect();
                Some(Series::new(*m, points))
            })
            .collect();
        if fraction.is_empty() {
            continue;
        }
        let unit = eval
            .config
            .as_ref()
            .map_or_else(|| "units of the data".into(), |c| space_unit(c, role));
        figure(
            file,
            &format!(
                "Command error in {name} space (MAE per dof, {unit}) in each tenth of the \
                 demo, averaged over the test demos, for the methods commanding that space (the \
                 filtered error there, each sample's command against its truth)"
            ),
            &|p| {
                line_chart(
                    p,
                    &format!("{name}-space command error by tenth of the demo"),
                    "fraction of the demo (centre of each tenth)",
                    &format!("{name} MAE per dof ({unit})"),
                    fraction.clone(),
                )
            },
        )?;
    }
    // Each LMO order's fusion run: its fused command's joint MAE and its LMO map's alone.
    let by_order: Vec<(f64, &crate::eval::Figures)> = (1..=5)
        .filter_map(|o| Some((f64::from(o), order_figures(eval, o)?)))
        .collect();
    let orders: Vec<(f64, f64)> = by_order
        .iter()
        .filter_map(|(o, m)| Some((*o, m.joint_mae?)))
        .collect();
    let mapped: Vec<(f64, f64)> = by_order
        .iter()
        .filter_map(|(o, m)| Some((*o, m.mapped_joint_mae?)))
        .collect();
    if orders.len() > 1 {
        let mut s = Vec::new();
        if let Some(k) = eval.methods.get("kinematic").and_then(|m| m.joint_mae) {
            s.push(Series::new("kinematic", vec![(1.0, k), (5.0, k)]));
        }
        s.push(Series::new("fusion", orders));
        if mapped.len() > 1 {
            s.push(Series::new(LMO_MAP_LINE, mapped));
        }
        let unit = eval.config.as_ref().map_or_else(
            || "units of the data".into(),
            |c| space_unit(c, Role::Joint),
        );
        figure(
            "lmo-order.svg",
            "Joint MAE against the LMO order: the fused command and the LMO map alone (the \
             paper's Fig. 7 maps through an EKF; the fusion weighs the map by its variance, so a \
             poor map moves the command little)",
            &|p| {
                line_chart(
                    p,
                    "LMO order",
                    "order o",
                    &format!("joint MAE ({unit})"),
                    s.clone(),
                )
            },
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
            &|p| bar_chart(p, "time per step", "µs", &bars),
        )?;
        let _ = writeln!(md, "| method | µs |\n|---|---|\n{}\n", timing.join("\n"));
    }
    let path = dir.join("report.md");
    write_atomic(&path, md.as_bytes())?;
    remove_stale(dir, &written)?;
    Ok(path)
}

/// Removes from `dir` the files of [`FILES`] not in `written`: figures of an earlier report that
/// this one does not show.
fn remove_stale(dir: &Path, written: &[&str]) -> Result<()> {
    for name in FILES.iter().filter(|n| !written.contains(n)) {
        let path = dir.join(name);
        match std::fs::symlink_metadata(&path) {
            Ok(m) if m.is_file() => std::fs::remove_file(&path).map_err(crate::error::io(path))?,
            _ => {}
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn corner_of(points: Vec<Point>) -> SeriesLabelPosition {
        let series = vec![Series::new("fusion", points)];
        legend_corner(&series, (0.0, 1.0), (0.0, 1.0))
    }

    /// The paper's claims on hand-made figures: each verdict and percentage as the figures
    /// give them, like compared with like.
    #[test]
    fn the_papers_claims_are_judged_on_the_figures() {
        use crate::eval::Figures;
        let fig = |joint: f64, task: f64, mapped: Option<f64>, us: f64| Figures {
            joint_mae: Some(joint),
            task_mae: Some(task),
            mapped_joint_mae: mapped,
            step_us: Some(us),
            ..Figures::default()
        };
        let methods = [
            ("fusion", fig(0.0066, 0.0120, Some(0.20), 4.0)),
            ("enkf", fig(0.0070, 0.0120, Some(0.20), 4.0)),
            ("ekf", fig(0.0068, 0.0110, None, 40.0)),
            ("ip-joint", fig(0.0100, 0.0, None, 10.0)),
            ("ip-task", fig(0.0, 0.0200, None, 10.0)),
            ("kinematic", fig(0.1000, 0.0120, None, 1.0)),
            ("fusion-o1", fig(0.0066, 0.0120, Some(0.40), 4.0)),
        ]
        .map(|(m, f)| (m.to_string(), f))
        .into_iter()
        .collect();
        let eval = Evaluation {
            dataset: "t".into(),
            methods,
            traces: Default::default(),
            error_by_fraction: Default::default(),
            first_test: None,
            config: Some(Config::built_in("ur5").unwrap()),
            skipped: Default::default(),
            filter_seeds: None,
        };
        let text = against_the_paper(&eval);
        for line in [
            "- fusion's joint MAE more than 33 % below the IP's (abstract, §7): 34.0 % below \
             (0.0066 against 0.0100): holds",
            "- fusion's task MAE more than 33 % below the IP's (abstract, §7): 40.0 % below \
             (0.0120 against 0.0200): holds",
            // fusion (fused) against the fused EKF, not the unfused enkf (which is worse).
            "- the EnKF's joint MAE below the EKF's (§6.3; `fusion` against `ekf`, both \
             commanding the fused estimate): 0.0066 against 0.0068: holds",
            "- the order-2 LMO map's joint MAE close to the kinematic map's, 20 % above it \
             (§6.2, through an EKF): 0.2000 against 0.1000, +100 %: does not hold (not within \
             50 %)",
            "- order 2's LMO map 33 % below order 1's in joint MAE (§6.2): 50.0 % below (0.2000 \
             against 0.4000): holds",
            "- the EnKF step faster than the EKF's, by 54.87 % in the paper (Table 5): 10.0× \
             faster here (4.00 against 40.00 µs): holds",
        ] {
            assert!(text.contains(line), "`{line}` not in:\n{text}");
        }

        // With a second filter seed at which fusion's joint MAE is 0.0070: each claim's range
        // over the seeds beside the verdict, which stays the config's seed's.
        let mut other = eval.clone();
        if let Some(f) = other.methods.get_mut("fusion") {
            f.joint_mae = Some(0.0070);
        }
        let mut eval = eval;
        eval.filter_seeds = Some(crate::eval::SeedSpread::of(&[(1, &eval), (2, &other)]));
        let text = against_the_paper(&eval);
        for line in [
            "- fusion's joint MAE more than 33 % below the IP's (abstract, §7): 34.0 % below \
             (0.0066 against 0.0100); at the spread table's 2 filter seeds 30.0 to 34.0 % \
             below, holding at 1 of them (the verdict is the config's seed's): holds",
            "- the EnKF's joint MAE below the EKF's (§6.3; `fusion` against `ekf`, both \
             commanding the fused estimate): 0.0066 against 0.0068; at the spread table's 2 \
             filter seeds -2.9 to 2.9 % above the EKF's (negative: below), holding at 1 of \
             them (the verdict is the config's seed's): holds",
        ] {
            assert!(text.contains(line), "`{line}` not in:\n{text}");
        }
    }

    /// A method keeps its colour from figure to figure, whatever else the figure draws.
    #[test]
    fn a_method_has_one_colour_in_every_figure() {
        let ekf = |others: &[&str]| {
            let names: Vec<String> = others.iter().map(|s| s.to_string()).collect();
            let at = names.iter().position(|n| n == "ekf").unwrap();
            series_colour(&names[at..=at], at, names.len())
        };
        let alone = ekf(&["ekf"]);
        assert_eq!(ekf(&["mean", "ekf", "enkf"]), alone);
        assert_eq!(ekf(&["enkf", "fusion", "ip-task", "ekf"]), alone);
        // A merged line takes its key method's (the first of FOCUS: the line on top), here
        // enkf's, whatever the order of its names; columns go by their place.
        let merged = ["kinematic".to_string(), "enkf".to_string()];
        assert_eq!(
            series_colour(&merged, 0, 3),
            series_colour(&merged[1..], 5, 9)
        );
        let fused = ["enkf".to_string(), "fusion".to_string()];
        assert_eq!(
            series_colour(&fused, 0, 3),
            series_colour(&fused[1..], 0, 1)
        );
        // The LMO map's line has a colour no method has.
        let map = series_colour(&[LMO_MAP_LINE.to_string()], 2, 3);
        assert!(COLOURS.iter().all(|&c| c != map));
        assert_eq!(series_colour(&["obj_x".to_string()], 1, 3), colour(1, 3));
        // Every method's colour is its own.
        let mut seen: Vec<usize> = METHOD_COLOURS.iter().map(|&(_, k)| k).collect();
        seen.sort_unstable();
        seen.dedup();
        assert_eq!(seen.len(), METHOD_COLOURS.len());
    }

    #[test]
    fn tick_labels_never_sign_zero() {
        assert_eq!(tick(-1e-17, 1), "0.0");
        assert_eq!(tick(-0.04, 1), "0.0");
        assert_eq!(tick(-0.1, 1), "-0.1");
        assert_eq!(tick(0.25, 2), "0.25");
        assert_eq!(tick_decimals(0.8), 2);
        assert_eq!(tick_decimals(0.11), 2);
        // plotters steps a span of 0.055 by 0.005: three decimals (two had labelled the ticks
        // 0.01, 0.01, 0.01, 0.02 in the handover report).
        assert_eq!(tick_decimals(0.055), 3);
        assert_eq!(tick_decimals(8.0), 1);
        assert_eq!(tick_decimals(0.011), 3);
    }

    /// The legend goes where the lines are not (it had covered the methods' lines where they
    /// end, in the upper right, as in the ur5 report's task figure).
    #[test]
    fn the_legend_takes_the_emptiest_corner() {
        let rising: Vec<Point> = (0..=100)
            .map(|k| (k as f64 / 100.0, k as f64 / 100.0))
            .collect();
        assert!(matches!(corner_of(rising), SeriesLabelPosition::UpperLeft));
        let falling: Vec<Point> = (0..=100)
            .map(|k| (k as f64 / 100.0, 1.0 - k as f64 / 100.0))
            .collect();
        assert!(matches!(
            corner_of(falling),
            SeriesLabelPosition::UpperRight
        ));
        let high: Vec<Point> = (0..=100).map(|k| (k as f64 / 100.0, 0.95)).collect();
        assert!(matches!(corner_of(high), SeriesLabelPosition::LowerRight));
    }
}
