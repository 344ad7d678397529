//! How the f32 step scales with the state length N, the ensemble size E and the observed dofs
//! M, next to the project's EKF on the same model: `cargo bench -p tandem-host --bench scaling`.
//!
//! Each sweep trains models from synthetic demos (smooth random curves), times the median
//! step over a replay, and prints per size the time, its ratio to the sweep's first size (the
//! baseline measured in the same run), the time per unit of the swept size (flat when the cost
//! is linear) and, where it is affordable, the EKF's time and the EKF/EnKF ratio. Timings are
//! medians of batches of steps, each size timed in three passes over the sweep and given the
//! median of its passes; the machine's load still moves them by ±30 % from run to run.

use std::{hint::black_box, path::Path, time::Instant};
use tandem_host::{
    baselines::Ekf, infer::observed_rows, metrics::median, train, Config, Demo, Model,
};

/// Basis functions per dof in every sweep.
const BASIS: usize = 16;
/// Training demos (E above this draws the other members from the demos' Gaussian).
const DEMOS: usize = 60;
/// Passes over each sweep's sizes (see `sweep`).
const PASSES: usize = 3;
/// Seconds of steps per size and pass.
const BUDGET: f64 = 0.2;
/// Largest N at which the EKF (O(N³) per step) is timed.
const EKF_MAX_N: usize = 500;

/// A 64-bit LCG: deterministic demos without another dependency.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A config with `m` observed dofs and `other` unobserved ones, split into spaces of at most
/// 16 dofs, `BASIS` Gaussians each: N = 2 + BASIS·(m + other).
fn config(m: usize, other: usize, e: usize) -> (Config, Vec<String>) {
    let mut text = format!("name = \"scaling\"\nrate_hz = 120\nscalar = \"f32\"\nensemble = {e}\n");
    let mut columns = Vec::new();
    let mut space = |role: &str, prefix: &str, dofs: usize, text: &mut String| {
        let names: Vec<String> = (0..dofs).map(|d| format!("{prefix}{d}")).collect();
        let quoted: Vec<String> = names.iter().map(|n| format!("\"{n}\"")).collect();
        text.push_str(&format!(
            "[[space]]\nname = \"{prefix}\"\nrole = \"{role}\"\ncolumns = [{}]\nbasis = {BASIS}\nwidth = 0.005\n",
            quoted.join(", ")
        ));
        columns.extend(names);
    };
    space("observed", "o", m, &mut text);
    let mut left = other;
    let mut g = 0;
    while left > 0 {
        let dofs = left.min(16);
        space("other", &format!("x{g}_"), dofs, &mut text);
        left -= dofs;
        g += 1;
    }
    let config = Config::parse(&text, Path::new("scaling.toml")).expect("scaling config");
    (config, columns)
}

/// `DEMOS` demos of 150–250 samples over `columns`, each column a sum of three sinusoids.
/// Each demo's length and each column's curve come from their own stream of `seed`, so that
/// the sweeps over N share their demos' lengths and observed curves and differ only in the
/// columns added (a shared stream had given every N its own data and phase behaviour, which
/// moved the N sweep's points by more than N itself does).
fn demos(columns: &[String], seed: u64) -> Vec<Demo> {
    (0..DEMOS)
        .map(|i| {
            // Stream 0 for the length, 1 + c for column c; a few draws mix the seed in.
            let stream = |k: u64| {
                let mut rng = Lcg(seed ^ ((i as u64 + 1) << 40) ^ (k << 16));
                (0..4).for_each(|_| _ = rng.next());
                rng
            };
            let t = 150 + (stream(0).next() * 100.0) as usize;
            let waves: Vec<[f64; 6]> = (0..columns.len())
                .map(|c| {
                    let mut rng = stream(c as u64 + 1);
                    std::array::from_fn(|_| rng.next())
                })
                .collect();
            let samples = (0..t)
                .map(|k| {
                    let s = k as f64 / (t - 1) as f64;
                    waves
                        .iter()
                        .map(|w| {
                            (0..3)
                                .map(|j| {
                                    w[2 * j]
                                        * (std::f64::consts::TAU * (j + 1) as f64 * s
                                            + 6.0 * w[2 * j + 1])
                                            .sin()
                                })
                                .sum()
                        })
                        .collect()
                })
                .collect();
            Demo::new(format!("scaling-{i}"), columns.to_vec(), samples)
        })
        .collect()
}

fn model(m: usize, other: usize, e: usize) -> (Model, Vec<Vec<f64>>) {
    let (config, columns) = config(m, other, e);
    let set = demos(&columns, 7 + (m * 1000) as u64);
    let model = train(&set[1..], &config).expect("training");
    let rows =
        observed_rows(&set[0], &config.observed_columns(), Path::new("scaling")).expect("rows");
    (model, rows)
}

/// Median over batches of the time per call of `step`, in µs, over at least `budget` seconds.
fn median_us(mut step: impl FnMut(usize), budget: f64) -> f64 {
    let mut batch = 1;
    loop {
        let start = Instant::now();
        for k in 0..batch {
            step(k);
        }
        if start.elapsed().as_secs_f64() > 2e-3 {
            break;
        }
        batch *= 2;
    }
    let mut times = Vec::new();
    let begin = Instant::now();
    let mut k = 0;
    while times.len() < 5 || begin.elapsed().as_secs_f64() < budget {
        let start = Instant::now();
        for _ in 0..batch {
            step(k);
            k += 1;
        }
        times.push(start.elapsed().as_secs_f64() * 1e6 / batch as f64);
    }
    median(&mut times)
}

fn enkf_us(model: &Model, rows: &[Vec<f64>]) -> f64 {
    let rows: Vec<Vec<f32>> = rows
        .iter()
        .map(|r| r.iter().map(|&v| v as f32).collect())
        .collect();
    let mut filter = model.filter::<f32>().expect("filter");
    median_us(
        |k| {
            if k % rows.len() == 0 {
                filter = model.filter::<f32>().expect("filter");
            }
            black_box(filter.step(Some(black_box(&rows[k % rows.len()]))).ok());
        },
        BUDGET,
    )
}

fn ekf_us(model: &Model, rows: &[Vec<f64>]) -> Option<f64> {
    if model.n() > EKF_MAX_N {
        return None;
    }
    let mut ekf = Ekf::new(model).ok()?;
    Some(median_us(
        |k| {
            if k % rows.len() == 0 {
                ekf = Ekf::new(model).expect("ekf");
            }
            black_box(ekf.step(Some(black_box(&rows[k % rows.len()]))));
        },
        BUDGET,
    ))
}

/// Times each (m, other, e) and prints the sweep's table against `swept`.
fn sweep(
    title: &str,
    swept: &str,
    sizes: &[(usize, usize, usize)],
    value: impl Fn(&Model) -> usize,
) {
    println!("\n{title}");
    println!(
        "{:>5} {:>5} {:>5} {:>11} {:>8} {:>13} {:>11} {:>9}",
        "N",
        "E",
        "M",
        "enkf µs",
        "ratio",
        format!("µs per {swept}"),
        "ekf µs",
        "ekf/enkf"
    );
    // Every size timed once per pass, the passes one after another, each size's figure the
    // median over the passes: a slow spell of the machine then moves every size alike instead
    // of the sizes it happens to fall on.
    let models: Vec<_> = sizes
        .iter()
        .map(|&(m, other, e)| model(m, other, e))
        .collect();
    let mut enkf = vec![Vec::new(); models.len()];
    let mut ekf = vec![Vec::new(); models.len()];
    for _ in 0..PASSES {
        for (k, (model, rows)) in models.iter().enumerate() {
            enkf[k].push(enkf_us(model, rows));
            if let Some(t) = ekf_us(model, rows) {
                ekf[k].push(t);
            }
        }
    }
    let mut first = None;
    let mut points = Vec::new();
    for (k, (model, _)) in models.iter().enumerate() {
        let t = median(&mut enkf[k]);
        let base = *first.get_or_insert(t);
        let ekf = (!ekf[k].is_empty()).then(|| median(&mut ekf[k]));
        points.push((value(model) as f64, t));
        println!(
            "{:>5} {:>5} {:>5} {:>11.2} {:>8.2} {:>13.4} {:>11} {:>9}",
            model.n(),
            model.e(),
            model.m(),
            t,
            t / base,
            t / value(model) as f64,
            ekf.map_or("—".into(), |v| format!("{v:.1}")),
            ekf.map_or("—".into(), |v| format!("{:.1}", v / t)),
        );
    }
    let (a, b, worst) = linear_fit(&points);
    println!(
        "least-squares line: {a:.2} µs + {b:.4} µs per {swept}; largest deviation from it {:.1} %",
        100.0 * worst
    );
}

/// The line t ≈ a + b·x through `points`, and the largest relative deviation of a point from
/// it: small when the cost is affine in x.
fn linear_fit(points: &[(f64, f64)]) -> (f64, f64, f64) {
    let n = points.len() as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(sx, sy), (x, y)| (sx + x, sy + y));
    let (mx, my) = (sx / n, sy / n);
    let (sxy, sxx) = points.iter().fold((0.0, 0.0), |(sxy, sxx), (x, y)| {
        (sxy + (x - mx) * (y - my), sxx + (x - mx) * (x - mx))
    });
    let b = sxy / sxx;
    let a = my - b * mx;
    let worst = points
        .iter()
        .map(|(x, y)| ((a + b * x) - y).abs() / y)
        .fold(0.0, f64::max);
    (a, b, worst)
}

fn main() {
    // `cargo test --benches` runs this with `--bench` absent: skip the timing there.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    // N = 2 + 16·(3 + other): 50, 98, 194, 498, 994 at E = 45, M = 3.
    sweep(
        "N sweep (E = 45, M = 3)",
        "N",
        &[(3, 0, 45), (3, 3, 45), (3, 9, 45), (3, 28, 45), (3, 59, 45)],
        Model::n,
    );
    // E sweep at N = 194, M = 3.
    sweep(
        "E sweep (N = 194, M = 3)",
        "E",
        &[
            (3, 9, 10),
            (3, 9, 20),
            (3, 9, 50),
            (3, 9, 100),
            (3, 9, 200),
            (3, 9, 500),
        ],
        Model::e,
    );
    // M sweep at N = 194, E = 45.
    sweep(
        "M sweep (N = 194, E = 45)",
        "M",
        &[
            (1, 11, 45),
            (2, 10, 45),
            (3, 9, 45),
            (6, 6, 45),
            (12, 0, 45),
        ],
        Model::m,
    );
}
