//! What the step benches share: a model trained on a built-in dataset at the DESIGN.md §8
//! reference size, and the observed rows of its first test demo to replay.

use tandem_host::{datasets, infer::observed_rows, train, Config, Model};

/// DESIGN.md §8's ensemble size for each reference config. The shipped `iiwa` and
/// `handwriting` configs leave E at the number of training demos (120 and 80, the datasets'
/// 140 and 100 less the held-out test demos); §8, after the paper's 140 iiwa training samples,
/// takes every demo, so the benches train with E set to it (the members past the demos drawn
/// from their N(μ, Σ), as `train` does for any E above the demo count).
pub const REFERENCE_E: [(&str, usize); 3] = [("ur5", 45), ("iiwa", 140), ("handwriting", 100)];

/// The built-in config `name`'s model at its §8 size and the rows to step it on.
pub fn model(name: &str) -> (Model, Vec<Vec<f64>>) {
    let mut config = Config::built_in(name).expect("built-in config");
    if let Some(&(_, e)) = REFERENCE_E.iter().find(|(n, _)| *n == name) {
        config.ensemble = Some(e);
    }
    let data = datasets::generate(name, datasets::DEFAULT_SEED).expect("dataset");
    let model = train(&data.train, &config).expect("training");
    assert_eq!(
        Some(model.e()),
        REFERENCE_E
            .iter()
            .find(|(n, _)| *n == name)
            .map(|&(_, e)| e),
        "{name}: the model's E is not the reference size"
    );
    let rows = observed_rows(
        &data.test[0],
        &config.observed_columns(),
        std::path::Path::new("bench"),
    )
    .expect("rows");
    (model, rows)
}
