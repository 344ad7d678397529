//! The filter step at the DESIGN.md §8 reference sizes, f32 and f64, on models trained from
//! the built-in datasets: criterion's lines per size and scalar, then a table of the same steps
//! timed in one pass, as ratios to this run's `handwriting` f32 step (the baseline) and f64 to
//! f32.

use criterion::{criterion_group, BenchmarkId, Criterion};
use std::hint::black_box;
use tandem_core::Real;
use tandem_host::{HostFilter, Model};

mod common;
use common::model;

fn bench_scalar<T: Real>(c: &mut Criterion, scalar: &str, models: &[(&str, Model, Vec<Vec<f64>>)]) {
    let mut group = c.benchmark_group(format!("step_{scalar}"));
    for (name, model, rows) in models {
        let rows_t: Vec<Vec<T>> = rows
            .iter()
            .map(|r| r.iter().map(|&v| T::from_f64(v)).collect())
            .collect();
        let fresh: HostFilter<T> = model.filter().expect("filter");
        let mut filter = model.filter::<T>().expect("filter");
        let mut k = 0;
        let id = BenchmarkId::new(
            *name,
            format!("N{}_E{}_M{}", model.n(), model.e(), model.m()),
        );
        group.bench_function(id, |b| {
            b.iter(|| {
                if k == rows_t.len() {
                    // Restart the interaction: what the firmware does by decoding again.
                    filter = model.filter::<T>().expect("filter");
                    k = 0;
                }
                let out = filter.step(Some(black_box(&rows_t[k])));
                k += 1;
                black_box(out)
            });
        });
        drop(fresh);
    }
    group.finish();
}

/// The three reference sizes' models and rows, `handwriting` (the baseline) first.
fn reference_models() -> Vec<(&'static str, Model, Vec<Vec<f64>>)> {
    ["handwriting", "ur5", "iiwa"]
        .into_iter()
        .map(|name| {
            let (m, r) = model(name);
            (name, m, r)
        })
        .collect()
}

fn steps(c: &mut Criterion) {
    let models = reference_models();
    bench_scalar::<f32>(c, "f32", &models);
    bench_scalar::<f64>(c, "f64", &models);
}

/// One replay's median step of `model` in scalar `T`, µs: the rows stepped in turn from a fresh
/// filter, `PASSES` times, each pass's mean per step.
fn median_step<T: Real>(model: &Model, rows: &[Vec<f64>]) -> f64 {
    const PASSES: usize = 41;
    let rows: Vec<Vec<T>> = rows
        .iter()
        .map(|r| r.iter().map(|&v| T::from_f64(v)).collect())
        .collect();
    let mut per_step = Vec::with_capacity(PASSES);
    for _ in 0..PASSES {
        let mut filter = model.filter::<T>().expect("filter");
        let start = std::time::Instant::now();
        for row in &rows {
            black_box(filter.step(Some(black_box(row))).ok());
        }
        per_step.push(start.elapsed().as_secs_f64() * 1e6 / rows.len().max(1) as f64);
    }
    tandem_host::metrics::median(&mut per_step)
}

/// The same steps timed again in one pass over the sizes, printed as ratios to this run's
/// `handwriting` f32 step (the baseline) and f64 to f32: criterion's lines give each size's
/// own figures, this table the ratios the issue asks a bench to report.
fn ratios() {
    let models = reference_models();
    let times: Vec<(f64, f64)> = models
        .iter()
        .map(|(_, m, r)| (median_step::<f32>(m, r), median_step::<f64>(m, r)))
        .collect();
    let base = times.first().map_or(f64::NAN, |t| t.0);
    println!("\nsame-run ratios (baseline: handwriting f32, {base:.2} µs)");
    println!(
        "{:<12} {:>14} {:>9} {:>9} {:>9} {:>8}",
        "size", "N, E, M", "f32 µs", "f64 µs", "f32/base", "f64/f32"
    );
    for ((name, m, _), (t32, t64)) in models.iter().zip(&times) {
        println!(
            "{:<12} {:>14} {:>9.2} {:>9.2} {:>9.2} {:>8.2}",
            name,
            format!("{}, {}, {}", m.n(), m.e(), m.m()),
            t32,
            t64,
            t32 / base,
            t64 / t32
        );
    }
}

criterion_group!(benches, steps);

fn main() {
    benches();
    ratios();
    criterion::Criterion::default()
        .configure_from_args()
        .final_summary();
}
