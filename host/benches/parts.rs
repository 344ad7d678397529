//! Where a step's time goes: the predict, the update and the estimate (the outputs and their
//! fusion) timed apart at the DESIGN.md §8 sizes, f32, on models trained from the built-in
//! datasets; each part as a share of their sum, which is the step. Run with
//! `cargo bench -p tandem-host --bench parts` (about 10 s).

use std::{hint::black_box, time::Instant};
use tandem_core::Status;
use tandem_host::Model;

mod common;
use common::model;

/// The built-in config `name`'s model and its rows in f32.
fn model_f32(name: &str) -> (Model, Vec<Vec<f32>>) {
    let (model, rows) = model(name);
    let rows = rows
        .iter()
        .map(|r| r.iter().map(|&v| v as f32).collect())
        .collect();
    (model, rows)
}

/// Median over `runs` passes of the demonstration of each part's mean time per step, in µs.
fn parts(model: &Model, rows: &[Vec<f32>], runs: usize) -> [f64; 3] {
    let mut per_run: [Vec<f64>; 3] = Default::default();
    for _ in 0..runs {
        let mut filter = model.filter::<f32>().expect("filter");
        let mut total = [0.0f64; 3];
        for row in rows {
            let t0 = Instant::now();
            filter.predict();
            let t1 = Instant::now();
            let status = filter
                .update(black_box(row))
                .map_or(Status::Missing, |s| s.0);
            let t2 = Instant::now();
            black_box(filter.estimate(status, 0.0));
            let t3 = Instant::now();
            total[0] += (t1 - t0).as_secs_f64();
            total[1] += (t2 - t1).as_secs_f64();
            total[2] += (t3 - t2).as_secs_f64();
        }
        for (times, t) in per_run.iter_mut().zip(total) {
            times.push(t * 1e6 / rows.len() as f64);
        }
    }
    per_run.map(|mut v| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    })
}

fn main() {
    // `cargo test --benches` runs this with `--bench` absent: skip the timing there.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    println!(
        "{:<12} {:>18} {:>18} {:>18} {:>10}",
        "config", "predict µs", "update µs", "estimate µs", "step µs"
    );
    for name in ["handwriting", "ur5", "iiwa"] {
        let (model, rows) = model_f32(name);
        let runs = (200_000 / (rows.len() * model.e())).clamp(5, 200);
        let [p, u, e] = parts(&model, &rows, runs);
        let sum = p + u + e;
        let share = |v: f64| format!("{v:.2} ({:.0} %)", 100.0 * v / sum);
        println!(
            "{name:<12} {:>18} {:>18} {:>18} {sum:>10.2}",
            share(p),
            share(u),
            share(e)
        );
    }
}
