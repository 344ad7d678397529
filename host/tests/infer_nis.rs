//! `tandem infer`'s `nis` column: a number only where the sample went through the innovation
//! test (accepted, partial, outlier); an empty cell where there was none (missing, or a refused
//! update: collapsed, rejected, overflow), never a 0 that reads like a perfect fit.

use tandem_core::Status;
use tandem_host::{
    datasets,
    infer::{write_outputs, SampleStatus, Step},
    train, Config,
};

/// The `nis` cell of each data row of `csv`, keyed by the row's status.
fn nis_cells(csv: &str) -> Vec<(String, String)> {
    csv.lines()
        .skip(1)
        .map(|line| {
            let cells: Vec<&str> = line.split(',').collect();
            (cells[1].to_string(), cells[2].to_string())
        })
        .collect()
}

#[test]
fn nis_is_an_empty_cell_when_no_update_was_made() {
    let config = Config::built_in("ur5").unwrap();
    let data = datasets::generate_sized("ur5", datasets::DEFAULT_SEED, 6).unwrap();
    let mut filter = train::train(&data.train, &config)
        .unwrap()
        .filter::<f32>()
        .unwrap();
    let shape = filter.estimate(Status::Missing, 0.0);
    let observed = vec![0.1; filter.observed_len()];
    let accepted = filter.step(Some(&observed)).unwrap();
    let missing = filter.step(None).unwrap();
    let refused = filter.estimate(Status::Missing, 0.0);
    let steps = [
        Step {
            output: accepted,
            status: SampleStatus::Filter(accepted.status),
        },
        Step {
            output: missing,
            status: SampleStatus::Filter(Status::Missing),
        },
        Step {
            output: refused,
            status: SampleStatus::Refused(tandem_core::Error::Collapsed),
        },
        Step {
            output: refused,
            status: SampleStatus::Refused(tandem_core::Error::NotPositiveDefinite),
        },
        Step {
            output: refused,
            status: SampleStatus::Refused(tandem_core::Error::Overflow),
        },
    ];
    let mut text = Vec::new();
    write_outputs(&mut text, &shape, &steps, &[], &[]).unwrap();
    let cells = nis_cells(&String::from_utf8(text).unwrap());
    let (status, nis) = &cells[0];
    assert!(
        status == "accepted" || status == "outlier",
        "{status} {nis}"
    );
    assert!(nis.parse::<f64>().is_ok_and(|v| v > 0.0), "{cells:?}");
    let empty: Vec<(&str, &str)> = cells[1..]
        .iter()
        .map(|(s, n)| (s.as_str(), n.as_str()))
        .collect();
    assert_eq!(
        empty,
        [
            ("missing", ""),
            ("collapsed", ""),
            ("rejected", ""),
            ("overflow", "")
        ]
    );
}
