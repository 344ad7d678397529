//! The filter step at the DESIGN.md §8 reference sizes, f32 and f64, on models trained from
//! the built-in datasets. Each group reports the `handwriting` size as the baseline it is
//! measured against in the same run (criterion's ratio: compare the lines of one group).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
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

fn steps(c: &mut Criterion) {
    let models: Vec<(&str, Model, Vec<Vec<f64>>)> = ["handwriting", "ur5", "iiwa"]
        .into_iter()
        .map(|name| {
            let (m, r) = model(name);
            (name, m, r)
        })
        .collect();
    bench_scalar::<f32>(c, "f32", &models);
    bench_scalar::<f64>(c, "f64", &models);
}

criterion_group!(benches, steps);
criterion_main!(benches);
