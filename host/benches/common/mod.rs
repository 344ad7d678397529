//! What the step benches share: a model trained on a built-in dataset and the observed rows of
//! its first test demo to replay.

use tandem_host::{datasets, infer::observed_rows, train, Config, Model};

/// The built-in config `name`'s model and the rows to step it on.
pub fn model(name: &str) -> (Model, Vec<Vec<f64>>) {
    let config = Config::built_in(name).expect("built-in config");
    let data = datasets::generate(name, datasets::DEFAULT_SEED).expect("dataset");
    let model = train(&data.train, &config).expect("training");
    let rows = observed_rows(
        &data.test[0],
        &config.observed_columns(),
        std::path::Path::new("bench"),
    )
    .expect("rows");
    (model, rows)
}
