//! The `tandem` command line. Exit codes: 0 success, 2 usage, 1 any other failure.

use clap::{Parser, Subcommand};
use std::{io::Write, path::PathBuf, process::ExitCode};
use tandem_host::{cli, Config};

/// Learn how a robot should respond to a person from demonstrations; run it live.
#[derive(Parser, Debug)]
#[command(
    name = "tandem",
    version,
    about = "Learn how a robot should respond to a person from demonstrations; run it live"
)]
struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Train a model from a folder of demos and write the .tdm file.
    Train {
        /// Config file, or the name of a built-in config (ur5, iiwa, handwriting, handover,
        /// intprim-handwriting).
        #[arg(long)]
        config: PathBuf,
        /// Folder of demo files (*.csv with a header row, or *.npy).
        #[arg(long)]
        demos: PathBuf,
        /// Model file to write (atomically).
        #[arg(long)]
        out: PathBuf,
    },
    /// Stream a demo's observed columns through a model sample by sample, as the board would.
    ///
    /// One output row per sample; its `status` is `accepted` (every observed value used),
    /// `partial` (some cells empty, the rest used), `missing` (no value: predict only),
    /// `outlier` (gated: predict only), or, where the update was refused and the predict stands,
    /// `collapsed` (every member predicts the same observation), `rejected` (the innovation
    /// covariance is not positive definite) or `overflow` (the update would overflow the
    /// state). `nis` is the sample's normalised innovation squared where it went through the
    /// innovation test (accepted, partial, outlier) and an empty cell where it did not
    /// (missing, collapsed, rejected, overflow).
    Infer {
        /// Model file.
        #[arg(long)]
        model: PathBuf,
        /// Demo file (CSV or .npy), or `-` for a CSV on standard input; empty cells (NaN in a
        /// .npy) are missing values.
        #[arg(long)]
        input: PathBuf,
        /// Output CSV (default: standard output).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also write the forecast of the rest of the trajectory at this sample (0-based) to
        /// the --out file with its extension replaced by `.forecast.csv` (`--out pred.csv gives
        /// pred.forecast.csv`), or to standard output after the outputs: one row per sample
        /// left (one at least), on phases spaced evenly from the estimate to 1 as numpy's
        /// linspace spaces them (a single row at the estimate itself).
        #[arg(long)]
        forecast: Option<usize>,
        /// Also write the input's observed values as the board image's recording (its
        /// `recording.f32`: M little-endian f32 a sample, in the model's observed column order,
        /// an empty cell as NaN, which the firmware takes as a non-finite sample), for
        /// make_assets (board/README.md).
        #[arg(long)]
        recording: Option<PathBuf>,
    },
    /// Show what is in a model file, and whether the shipped board image takes it as is (if
    /// not, what to change).
    Inspect {
        /// Model file.
        model: PathBuf,
    },
    /// Evaluate every method on a train/test split and print the accuracy table.
    Eval {
        /// Config file or built-in name; a config naming a built-in dataset generates it when no
        /// folders are given.
        #[arg(long)]
        config: PathBuf,
        /// Training demo folder.
        #[arg(long)]
        train: Option<PathBuf>,
        /// Test demo folder (default with --train: every fifth training demo is held out).
        #[arg(long)]
        test: Option<PathBuf>,
        /// Also write the figures as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Also write the Markdown + SVG report into this folder.
        #[arg(long)]
        report: Option<PathBuf>,
        /// Run the intprim forecast protocol (shared/data/README.md: after each sample, forecast
        /// the rest of the task space from the phase estimate to 1), for the `fcst RMSE` and
        /// `fcst phase` columns: O(T²) per demo.
        #[arg(long)]
        forecast: bool,
        /// Seed of a generated dataset (not with --train: demos read from folders are not
        /// generated).
        #[arg(long, default_value_t = tandem_host::datasets::DEFAULT_SEED, conflicts_with = "train")]
        seed: u64,
        /// Also run the whole evaluation at K filter seeds (the config's `seed` and the K − 1
        /// after it, on the same data: K times the time) and print each method's figures as the
        /// mean and range over them: a difference between methods within that range is no
        /// ranking. The methods that draw no random numbers (EKF, IP, mean) give the same
        /// figures at every seed. The main table stays the config's seed's.
        #[arg(long, value_name = "K", value_parser = clap::value_parser!(u32).range(2..=1000))]
        filter_seeds: Option<u32>,
    },
    /// Write a built-in synthetic dataset as CSV files (DIR/train, DIR/test).
    Dataset {
        /// handwriting, ur5 or iiwa.
        name: String,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Generator seed.
        #[arg(long, default_value_t = tandem_host::datasets::DEFAULT_SEED)]
        seed: u64,
    },
    /// Time the filter step of a model, to know before flashing whether it fits the loop.
    Bench {
        /// Model file.
        #[arg(long, conflicts_with = "config")]
        model: Option<PathBuf>,
        /// Or a config naming a built-in dataset: train on it first.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Steps to time, at most 10000000 (the times are kept to take their median).
        #[arg(long, default_value_t = 20_000, value_parser = clap::value_parser!(u64).range(1..=cli::MAX_BENCH_STEPS))]
        steps: u64,
        /// Also time the project's EKF on the same model and observations (as many steps;
        /// with --config only: a model file does not keep the training covariance the EKF
        /// starts from).
        #[arg(long, requires = "config", conflicts_with = "model")]
        ekf: bool,
        /// With --config: train with this ensemble size E in place of the config's, e.g. the
        /// design's reference sizes (`iiwa` 140, `handwriting` 100; the shipped configs keep
        /// E at the number of training demos, 120 and 80).
        #[arg(long, requires = "config", conflicts_with = "model", value_parser = clap::value_parser!(u16).range(2..))]
        ensemble: Option<u16>,
        /// Also write the figures as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// The main job: train on the built-in UR5 dataset, replay a held-out demo through the
    /// firmware loop, print the accuracy table and write the report.
    Demo {
        /// Report folder.
        #[arg(long, default_value = "tandem-report")]
        out: PathBuf,
        /// Number of demos to generate, 3 to 1000 (60 is the paper's size): three quarters
        /// train, the rest are held out, and training needs at least two.
        #[arg(long, default_value_t = 60, value_parser = clap::value_parser!(u64).range(cli::DEMO_SIZES))]
        demos: u64,
    },
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        // A reader that stopped reading (`| head`) is not a failure: stop quietly.
        Err(err) if closed_pipe(&err) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {}", tandem_host::error::report(&err));
            let usage = err
                .downcast_ref::<tandem_host::Error>()
                .is_some_and(|e| matches!(e, tandem_host::Error::Usage(_)));
            ExitCode::from(if usage { 2 } else { 1 })
        }
    }
}

/// Whether `err` is a write to a pipe whose reader has gone: standard output, or an output
/// written through to one (`--out /dev/stdout | head`). Only writes meet a broken pipe.
fn closed_pipe(err: &anyhow::Error) -> bool {
    let broken = |e: &std::io::Error| e.kind() == std::io::ErrorKind::BrokenPipe;
    match err.downcast_ref::<tandem_host::Error>() {
        Some(tandem_host::Error::Io { source, .. }) => broken(source),
        Some(_) => false,
        None => err.downcast_ref::<std::io::Error>().is_some_and(broken),
    }
}

/// Standard output for a command's text ([`shown`] names it in a write's error). A reader that
/// stopped reading (`| head`) is not a failure: by default the rest of the text is dropped and
/// the command goes on to the files it still has to write (`--json`, `--report`: they had been
/// skipped); where standard output is the command's output itself (`tandem infer` without
/// `--out`) the closed pipe ends the command, quietly ([`closed_pipe`]).
struct Stdout<'a> {
    inner: std::io::StdoutLock<'a>,
    /// The reader has gone: drop what is written.
    closed: bool,
    /// Report the closed pipe as an error (ending the command) instead.
    stop_when_closed: bool,
}

impl Stdout<'_> {
    /// What becomes of a write's error `e`.
    fn failed(&mut self, e: std::io::Error) -> std::io::Result<()> {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            if self.stop_when_closed {
                return Err(e);
            }
            self.closed = true;
            return Ok(());
        }
        Err(e)
    }
}

impl Write for Stdout<'_> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.closed {
            return Ok(buf.len());
        }
        match self.inner.write(buf) {
            Err(e) => self.failed(e).map(|()| buf.len()),
            written => written,
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        if self.closed {
            return Ok(());
        }
        match self.inner.flush() {
            Err(e) => self.failed(e),
            done => done,
        }
    }
}

/// A write to standard output's result, its error naming `<stdout>`.
fn shown(written: std::io::Result<()>) -> Result<(), tandem_host::Error> {
    written.map_err(|source| tandem_host::Error::Io {
        path: "<stdout>".into(),
        source,
    })
}

fn run(args: Args) -> anyhow::Result<()> {
    let stdout = std::io::stdout();
    let mut out = Stdout {
        inner: stdout.lock(),
        closed: false,
        // `tandem infer` to standard output: no file comes after its rows.
        stop_when_closed: matches!(args.command, Command::Infer { out: None, .. }),
    };
    match args.command {
        Command::Train {
            config,
            demos,
            out: path,
        } => {
            // The config's own errors first, then the outputs', both before the work.
            let loaded = Config::load(&config)?;
            cli::check_train_outputs(&config, &demos, &path)?;
            let config_path = config;
            let config = loaded;
            let summary = cli::train(&config, &demos, &path)?;
            // The config's source second: a file named like a built-in config is read instead.
            let (first, rest) = summary.split_once('\n').unwrap_or((&summary, ""));
            let said = writeln!(out, "{first}")
                .and_then(|()| writeln!(out, "config     {}", cli::config_source(&config_path)))
                .and_then(|()| write!(out, "{rest}"))
                .and_then(|()| out.flush());
            said.map_err(|e| {
                anyhow::anyhow!("<stdout>: {e}; the model was written to {}", path.display())
            })?;
        }
        Command::Infer {
            model,
            input,
            out: path,
            forecast,
            recording,
        } => {
            // `-` is standard input, as for most tools (it had been a file named `-`).
            let input = if input.as_os_str() == "-" {
                PathBuf::from("/dev/stdin")
            } else {
                input
            };
            let outputs = cli::InferOutputs {
                out: path.as_deref(),
                forecast,
                recording: recording.as_deref(),
            };
            for warning in cli::infer(&model, &input, &outputs, &mut out)? {
                eprintln!("warning: {warning}");
            }
        }
        Command::Inspect { model } => {
            let text = cli::inspect(&model)?;
            shown(write!(out, "{text}"))?;
        }
        Command::Eval {
            config,
            train,
            test,
            json,
            report,
            forecast,
            seed,
            filter_seeds,
        } => {
            let loaded = Config::load(&config)?;
            cli::check_eval_outputs(
                &config,
                train.as_deref(),
                test.as_deref(),
                json.as_deref(),
                report.as_deref(),
            )?;
            let config = loaded;
            let eval = cli::eval(
                &config,
                train.as_deref(),
                test.as_deref(),
                forecast,
                seed,
                filter_seeds.unwrap_or(1),
            )?;
            shown(write!(out, "{}", tandem_host::eval::table(&eval)))?;
            // The report first: it creates its folder, where the JSON may go.
            if let Some(dir) = report {
                let path = tandem_host::report::write(&eval, &dir, "")?;
                shown(writeln!(out, "report: {}", path.display()))?;
            }
            if let Some(path) = json {
                let text = serde_json::to_string_pretty(&eval)?;
                tandem_host::io::write_atomic(&path, text.as_bytes())?;
            }
        }
        Command::Dataset {
            name,
            out: dir,
            seed,
        } => {
            shown(writeln!(out, "{}", cli::dataset(&name, &dir, seed)?))?;
        }
        Command::Bench {
            model,
            config,
            steps,
            ekf,
            ensemble,
            json,
        } => {
            let loaded = config.as_deref().map(Config::load).transpose()?;
            cli::check_bench_outputs(model.as_deref(), config.as_deref(), json.as_deref())?;
            let mut config = loaded;
            if let (Some(config), Some(e)) = (config.as_mut(), ensemble) {
                config.ensemble = Some(usize::from(e));
            }
            let steps = usize::try_from(steps)?;
            let f = cli::bench(
                model.as_deref(),
                config.as_ref(),
                steps,
                ekf.then_some(steps),
            )?;
            shown(writeln!(
                out,
                "N = {}, E = {}, M = {}, {}: median step {:.2} µs (p90 {:.2} µs) over {} step{}; {:.2} % of a {:.0} Hz tick",
                f.n, f.e, f.m, f.scalar, f.step_us, f.step_us_p90, f.steps,
                if f.steps == 1 { "" } else { "s" }, f.budget_share * 100.0,
                1.0 / (f.step_us / f.budget_share / 1e6)
            ))?;
            if let (Some(ekf_us), Some(ratio)) = (f.ekf_step_us, f.ekf_ratio) {
                shown(writeln!(
                    out,
                    "EKF (f64, same model and observations): median step {ekf_us:.2} µs; the EnKF step is {}",
                    cli::speedup(ratio)
                ))?;
            }
            if let Some(paired) = f.ekf_ratio_paired {
                shown(writeln!(
                    out,
                    "paired: the EnKF step is {} (median over {} rounds, each timing one pass of both over the same observations in turn: steadier where the machine's speed drifts)",
                    cli::speedup(paired),
                    cli::PAIRED_ROUNDS
                ))?;
            }
            if let Some(path) = json {
                tandem_host::io::write_atomic(&path, serde_json::to_string_pretty(&f)?.as_bytes())?;
            }
        }
        Command::Demo { out: dir, demos } => {
            let text = cli::demo(&dir, usize::try_from(demos)?)?;
            shown(write!(out, "{text}"))?;
        }
    }
    // StdoutLock is line-buffered: what is left unflushed fails here, not unseen at exit.
    shown(out.flush())?;
    Ok(())
}
