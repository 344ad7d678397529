//! Writes the board image's assets with nothing but tandem-core and this crate:
//!
//! - `model.tdm`: a synthetic model of the `ur5` size (DESIGN.md §8: O 3×13 width 0.01, T 3×9
//!   width 0.01, J 6×9 width 0.04, LMO order 2, so N = 158; E = 45; M = 3), one member per
//!   synthetic demonstration of 200 to 399 samples;
//! - `recording.f32`: one more interaction, 300 samples of the observed hand (little-endian
//!   `f32` rows of 3 values, metres, with 5 mm of sensor noise);
//! - `expected.f32`: the fused joint commands (6 `f32` a tick, radians) of the host replay of
//!   that recording through the firmware loop: what the board image's `TANDEM_OUTPUT` must hold.
//!
//! ```text
//! cargo run -p tandem-firmware-sim --example make_assets -- board/assets
//! cargo run -p tandem-firmware-sim --example make_assets -- DIR --fusion full
//! cargo run -p tandem-firmware-sim --example make_assets -- DIR --relaxation 0.5
//! cargo run -p tandem-firmware-sim --example make_assets -- DIR --model M.tdm [--recording R.f32]
//! ```
//!
//! `--fusion full` gives the synthetic model the full-covariance fusion (default `diagonal`),
//! `--relaxation A` a relaxation to the prior perturbations α = A (`Params::relaxation`;
//! default none).
//! `--model` takes a model file instead of the synthetic one (e.g. `tandem train`'s),
//! `--recording` a recording instead of the synthetic one (any number of samples, M
//! little-endian `f32` each, in the model's observed column order: `tandem infer --model M.tdm
//! --input DEMO.csv --recording R.f32` writes one, reading the columns by name; a raw recording
//! has no header, so this example can check only that it holds whole samples); either is
//! copied into DIR and the replay's output written beside them, for `board/size.sh --assets
//! DIR`.
//!
//! The replay runs at the image's sizes, `board/src/size.rs` (N, E, M, JOINTS, RATE_HZ), which
//! this example reads as the image does: for a model of another size, set them there (`tandem
//! inspect MODEL` says what to set) and both follow. The synthetic model and recording are of
//! the `ur5` size only.
//!
//! The demonstrations are a handover-like family: the hand reaches out, the arm comes to meet
//! it, and two latent values per demonstration move where they meet; the weights are ridge fits
//! of each trajectory, so the members are as smooth and as correlated across spaces as trained
//! ones. The generator is deterministic: the same code gives the same bytes.

use std::{error::Error, f64::consts::PI, fs, path::PathBuf};
use tandem_core::{
    model, standard_normal, Basis, Fusion, Layout, Noise, Params, Pcg32, Real, Role, Space,
    Storage, PHASE,
};
use tandem_firmware_sim::{
    replay::{ManualClock, RecordingActuator, ReplaySensor, Rows},
    Config, Devices, Firmware,
};

// The image's sizes: the replay's storage, joints and rate.
#[path = "../../board/src/size.rs"]
mod board_size;
use board_size::{E, JOINTS, M, N, RATE_HZ};

/// The synthetic model's sizes (N, E, M, joints: the `ur5` size of DESIGN.md §8).
const SYNTHETIC_N: usize = 158;
const SYNTHETIC_E: usize = 45;
const SYNTHETIC_M: usize = 3;
const SYNTHETIC_JOINTS: usize = 6;
const RECORDING_LEN: usize = 300;
/// Sensor noise of the recording (metres), and the part of R it accounts for.
const SENSOR_NOISE: f64 = 0.005;
/// Ridge of the basis fits.
const RIDGE: f64 = 1e-4;
const SEED: u64 = 0x7461_6e64_656d; // "tandem"

/// (role, dofs, basis count, width), DESIGN.md §8 `ur5`.
const SPACES: [(Role, u16, u16, f64); 3] = [
    (Role::Observed, 3, 13, 0.01),
    (Role::Task, 3, 9, 0.01),
    (Role::Joint, 6, 9, 0.04),
];

const Q0: [f64; SYNTHETIC_JOINTS] = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0];
const QA: [f64; SYNTHETIC_JOINTS] = [0.4, -0.3, 0.5, -0.2, 0.1, 0.3];
const QB: [f64; SYNTHETIC_JOINTS] = [0.10, 0.05, -0.08, 0.03, 0.02, -0.04];
const QC: [f64; SYNTHETIC_JOINTS] = [-0.05, 0.08, 0.04, -0.06, 0.03, 0.02];

/// One demonstration's hidden variation.
#[derive(Clone, Copy)]
struct Latent {
    z: [f64; 2],
    wiggle: f64,
    wiggle_phase: f64,
}

impl Latent {
    fn draw(rng: &mut Pcg32) -> Self {
        let mut normal = || standard_normal::<f64, _>(rng);
        let z = [normal(), normal()];
        let wiggle = 0.01 * normal();
        let wiggle_phase = PI * (1.0 + normal().clamp(-1.0, 1.0));
        Self {
            z,
            wiggle,
            wiggle_phase,
        }
    }

    /// Every dof of space `g` at phase `d` (metres for O and T, radians for J).
    fn values(&self, g: usize, d: f64) -> Vec<f64> {
        let s = d * d * (3.0 - 2.0 * d); // smoothstep: reach and settle
        let bump = (PI * d).sin();
        let wig = self.wiggle * (2.0 * PI * d + self.wiggle_phase).sin();
        let [z0, z1] = self.z;
        match g {
            0 => vec![
                0.30 + 0.25 * s + 0.05 * z0 * s + wig,
                0.10 * bump + 0.05 * z1 * s,
                0.20 + 0.10 * s + 0.03 * (z0 - z1) * bump,
            ],
            1 => vec![
                0.60 - 0.15 * s + 0.05 * z0 * s,
                -0.10 + 0.05 * z1 * s + 0.5 * wig,
                0.30 + 0.05 * bump + 0.02 * z0 * s,
            ],
            _ => (0..SYNTHETIC_JOINTS)
                .map(|j| Q0[j] + (QA[j] + QB[j] * z0 + QC[j] * z1) * s + 2.0 * wig * bump)
                .collect(),
        }
    }
}

fn basis(g: usize) -> Basis<f64> {
    Basis::new(SPACES[g].2, SPACES[g].3)
}

/// Ridge fit w = (ΦᵀΦ + λI)⁻¹ Φᵀ y (DESIGN.md §3, Fitting), by Cholesky.
fn fit(basis: &Basis<f64>, y: &[f64]) -> Vec<f64> {
    let b = usize::from(basis.count);
    let t = y.len();
    let mut a = vec![0.0; b * b];
    let mut rhs = vec![0.0; b];
    let mut phi = vec![0.0; b];
    for (k, &yk) in y.iter().enumerate() {
        basis.eval(k as f64 / (t - 1) as f64, &mut phi);
        for i in 0..b {
            rhs[i] += phi[i] * yk;
            for j in 0..b {
                a[i * b + j] += phi[i] * phi[j];
            }
        }
    }
    for i in 0..b {
        a[i * b + i] += RIDGE;
    }
    // In place: a's lower triangle becomes L with LLᵀ = a.
    for j in 0..b {
        let d = a[j * b + j] - (0..j).map(|k| a[j * b + k] * a[j * b + k]).sum::<f64>();
        a[j * b + j] = d.sqrt();
        for i in j + 1..b {
            let s = a[i * b + j] - (0..j).map(|k| a[i * b + k] * a[j * b + k]).sum::<f64>();
            a[i * b + j] = s / a[j * b + j];
        }
    }
    for i in 0..b {
        rhs[i] = (rhs[i] - (0..i).map(|k| a[i * b + k] * rhs[k]).sum::<f64>()) / a[i * b + i];
    }
    for i in (0..b).rev() {
        rhs[i] = (rhs[i] - (i + 1..b).map(|k| a[k * b + i] * rhs[k]).sum::<f64>()) / a[i * b + i];
    }
    rhs
}

/// φ(d)ᵀ w.
fn value(basis: &Basis<f64>, w: &[f64], d: f64) -> f64 {
    let mut phi = vec![0.0; usize::from(basis.count)];
    basis.eval(d, &mut phi);
    phi.iter().zip(w).map(|(p, w)| p * w).sum()
}

/// One member: its state and the mean squared fit residual of each observed dof.
fn member(latent: &Latent, len: usize) -> (Vec<f64>, Vec<f64>) {
    let phases: Vec<f64> = (0..len).map(|k| k as f64 / (len - 1) as f64).collect();
    let mut weights = Vec::new();
    let mut residual = Vec::new();
    for (g, &(_, dofs, _, _)) in SPACES.iter().enumerate() {
        let basis = basis(g);
        let traj: Vec<Vec<f64>> = phases.iter().map(|&d| latent.values(g, d)).collect();
        let mut space = Vec::new();
        for dof in 0..usize::from(dofs) {
            let y: Vec<f64> = traj.iter().map(|v| v[dof]).collect();
            let w = fit(&basis, &y);
            if g == 0 {
                let mse = phases
                    .iter()
                    .zip(&y)
                    .map(|(&d, &yk)| (value(&basis, &w, d) - yk).powi(2))
                    .sum::<f64>()
                    / len as f64;
                residual.push(mse);
            }
            space.push(w);
        }
        weights.push(space);
    }
    // LMO (eq. 8–10): L = ξ^J ξ^Tᵀ / ‖ξ^T‖², column-major 6×3, from the fitted trajectories.
    // L' is the secant over the whole demonstration, not the one-sample difference of DESIGN.md
    // §3: the order-2 Taylor step then lands on the demonstration's final L, which keeps ξ^J*
    // near ξ^J throughout for this synthetic family.
    let step = 1.0 / (len - 1) as f64;
    let lmo_at = |d: f64| -> Vec<f64> {
        let xt: Vec<f64> = weights[1].iter().map(|w| value(&basis(1), w, d)).collect();
        let xj: Vec<f64> = weights[2].iter().map(|w| value(&basis(2), w, d)).collect();
        let norm: f64 = xt.iter().map(|v| v * v).sum();
        let mut l = vec![0.0; SYNTHETIC_JOINTS * 3];
        for c in 0..3 {
            for i in 0..SYNTHETIC_JOINTS {
                l[c * SYNTHETIC_JOINTS + i] = xj[i] * xt[c] / norm;
            }
        }
        l
    };
    let (l0, l1) = (lmo_at(0.0), lmo_at(1.0));
    let mut x = vec![0.0, step];
    x.extend(&l0);
    x.extend(l1.iter().zip(&l0).map(|(b, a)| b - a));
    // Each space's weights function after function (the state layout): weight k of every dof,
    // then weight k + 1.
    for space in &weights {
        let count = space.first().map_or(0, Vec::len);
        x.extend((0..count).flat_map(|k| space.iter().map(move |w| w[k])));
    }
    (x, residual)
}

fn params(
    variance: &[f64],
    fusion: Fusion,
    relaxation: Option<f32>,
    rate_hz: u32,
) -> Result<Params<f32>, Box<dyn Error>> {
    let mut spaces = heapless::Vec::new();
    for (role, dofs, count, width) in SPACES {
        spaces
            .push(Space {
                role,
                dofs,
                basis: Basis::new(count, width as f32),
            })
            .map_err(|_| "too many spaces")?;
    }
    let measurement_variance = variance.iter().map(|&v| v as f32).collect();
    Ok(Params {
        layout: Layout {
            spaces,
            lmo_order: 2,
        },
        members: SYNTHETIC_E as u16,
        measurement_variance,
        // δ̇ noise for demos of 200–400 samples: a random walk of ~10 % of δ̇ over a demo.
        noise: Noise {
            phase: 0.0,
            phase_velocity: 2e-5,
            lmo: 0.0,
        },
        phase_velocity_min: 0.5 / 399.0,
        phase_velocity_max: 2.0 / 199.0,
        gate: None,
        fusion,
        seed: SEED,
        // The recording's rate: the firmware checks it against its loop's at boot.
        rate_millihertz: Some(rate_hz * 1000),
        relaxation,
    })
}

fn le_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// The command line: the output folder and the options of the module docs.
struct Options {
    dir: PathBuf,
    fusion: Fusion,
    relaxation: Option<f32>,
    model: Option<PathBuf>,
    recording: Option<PathBuf>,
}

impl Options {
    fn parse() -> Result<Self, Box<dyn Error>> {
        const USAGE: &str = "usage: make_assets OUTPUT_DIR [--fusion diagonal|full] \
                             [--relaxation A] [--model MODEL.tdm] [--recording RECORDING.f32]";
        let mut args = std::env::args().skip(1);
        let mut dir = None;
        let (mut fusion, mut relaxation, mut model, mut recording) = (None, None, None, None);
        while let Some(arg) = args.next() {
            let mut value = || args.next().ok_or(USAGE);
            match arg.as_str() {
                "--fusion" => {
                    fusion = Some(match value()?.as_str() {
                        "diagonal" => Fusion::Diagonal,
                        "full" => Fusion::Full,
                        other => return Err(format!("--fusion {other}: {USAGE}").into()),
                    });
                }
                "--relaxation" => {
                    let v = value()?;
                    let l = v
                        .parse::<f32>()
                        .map_err(|_| format!("--relaxation {v}: {USAGE}"))?;
                    relaxation = Some(l);
                }
                "--model" => model = Some(PathBuf::from(value()?)),
                "--recording" => recording = Some(PathBuf::from(value()?)),
                _ if dir.is_none() && !arg.starts_with("--") => dir = Some(PathBuf::from(arg)),
                _ => return Err(USAGE.into()),
            }
        }
        if (fusion.is_some() || relaxation.is_some()) && model.is_some() {
            return Err(
                "--fusion and --relaxation are the synthetic model's; a --model has its own".into(),
            );
        }
        Ok(Self {
            dir: dir.ok_or(USAGE)?,
            fusion: fusion.unwrap_or(Fusion::Diagonal),
            relaxation,
            model,
            recording,
        })
    }
}

/// The synthetic model's file, of demos at `rate_hz`, and its measurement variance R.
fn synthetic_model(
    fusion: Fusion,
    relaxation: Option<f32>,
    rate_hz: u32,
) -> Result<(Vec<u8>, Vec<f32>), Box<dyn Error>> {
    let mut rng = Pcg32::new(SEED, 1);
    let mut ensemble = Vec::with_capacity(SYNTHETIC_E * SYNTHETIC_N);
    let mut variance = vec![0.0; SYNTHETIC_M];
    for _ in 0..SYNTHETIC_E {
        let latent = Latent::draw(&mut rng);
        let len = 200 + (f64::uniform(&mut rng) * 200.0) as usize;
        let (x, residual) = member(&latent, len.min(399));
        assert_eq!(x.len(), SYNTHETIC_N, "state length");
        ensemble.extend(x.iter().map(|&v| v as f32));
        for (r, e) in variance.iter_mut().zip(residual) {
            *r += e / SYNTHETIC_E as f64;
        }
    }
    // eq. 30: the fit residual, plus the sensor noise the recording carries.
    variance
        .iter_mut()
        .for_each(|r| *r += SENSOR_NOISE * SENSOR_NOISE);
    let params = params(&variance, fusion, relaxation, rate_hz)?;
    let mut bytes = vec![0u8; model::encoded_len(&params)?];
    let len = model::encode(&params, &ensemble, &mut bytes)?;
    bytes.truncate(len);
    Ok((bytes, params.measurement_variance.to_vec()))
}

/// The synthetic interaction to replay: a new latent, 300 samples, noisy hand positions.
fn synthetic_recording() -> (Vec<f32>, Latent) {
    let mut rng = Pcg32::new(SEED, 2);
    let latent = Latent::draw(&mut rng);
    let mut rows = Vec::with_capacity(RECORDING_LEN * SYNTHETIC_M);
    for k in 0..RECORDING_LEN {
        let d = k as f64 / (RECORDING_LEN - 1) as f64;
        for v in latent.values(0, d) {
            rows.push((v + SENSOR_NOISE * standard_normal::<f64, _>(&mut rng)) as f32);
        }
    }
    (rows, latent)
}

/// Why the image cannot take the model of `path`, every size at once (the boot names only the
/// first): `None` when its scalar and N, E, M are the image's.
fn size_mismatch(path: &std::path::Path, bytes: &[u8]) -> Option<String> {
    let header = match model::read_header(bytes) {
        Ok(header) => header,
        Err(e) => return Some(format!("{}: {e}", path.display())),
    };
    let mut wrong = Vec::new();
    if header.scalar != 4 {
        wrong.push(format!(
            "it is f{}, and the board runs f32 models: train it with scalar = \"f32\"",
            u32::from(header.scalar) * 8
        ));
    }
    let sizes: Vec<String> = [("N", header.n, N), ("E", header.e, E), ("M", header.m, M)]
        .iter()
        .filter(|&&(_, found, built)| found as usize != built)
        .map(|(name, found, _)| format!("{name} = {found}"))
        .collect();
    if !sizes.is_empty() {
        wrong.push(format!(
            "set {} in board/src/size.rs (which sizes both the image and this replay; `tandem \
             inspect {}` says whether the board has room)",
            sizes.join(", "),
            path.display()
        ));
    }
    (!wrong.is_empty()).then(|| {
        format!(
            "{}: the board image is built for Storage<f32, {N}, {E}, {M}>, the model is \
             N = {}, E = {}, M = {}: {}",
            path.display(),
            header.n,
            header.e,
            header.m,
            wrong.join("; ")
        )
    })
}

/// What the replay of a recording through the board's loop gave.
struct Replay {
    /// The fused joint commands, `JOINTS` a tick.
    commands: Vec<f32>,
    counters: tandem_firmware_sim::Counters,
    /// The ensemble's mean phase at the end.
    phase: Option<f32>,
}

/// Boots `model` in the image's storage with the loop at `rate_hz` and replays `rows` (M
/// values a sample) through it.
fn replay(model: &[u8], rows: &[f32], rate_hz: u32) -> Result<Replay, String> {
    let ticks = rows.len() / M;
    let mut storage = Box::new(Storage::<f32, N, E, M>::new());
    let mut commands = vec![0.0f32; ticks * JOINTS];
    let mut devices = Devices {
        clock: ManualClock::new(),
        sensor: ReplaySensor::<M>::new(Rows::Values(rows), rate_hz),
        actuator: RecordingActuator::<JOINTS>::new(&mut commands),
        log: (),
    };
    // The image's loop runs at its RATE_HZ: so does the replay (the firmware refuses a model
    // trained at another rate).
    let config = Config {
        rate_hz,
        ..Config::DEFAULT
    };
    let mut firmware: Firmware<N, E, M> = Firmware::boot(model, &mut storage, config, &mut devices);
    if let Some(fault) = firmware.fault() {
        return Err(format!(
            "the model does not boot in the board's Storage<f32, {N}, {E}, {M}> with {JOINTS} \
             joints at {rate_hz} Hz: {fault} (board/src/size.rs sets the image's JOINTS and \
             RATE_HZ; `tandem inspect MODEL` says what the model needs)"
        ));
    }
    firmware.run(&mut devices, ticks as u32);
    let counters = *firmware.counters();
    let phase = firmware
        .filter()
        .map(|f| f.members().map(|x| x[PHASE]).sum::<f32>() / E as f32);
    let commands = devices.actuator.recorded().to_vec();
    Ok(Replay {
        commands,
        counters,
        phase,
    })
}

fn main() {
    // A plain `error: …` line and status 1 (returning the error would print its Debug form).
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), Box<dyn Error>> {
    let options = Options::parse()?;
    let dir = options.dir;
    let synthetic = (SYNTHETIC_N, SYNTHETIC_E, SYNTHETIC_M, SYNTHETIC_JOINTS);
    let image = (N, E, M, JOINTS);
    if options.model.is_none() && image != synthetic {
        return Err(format!(
            "the synthetic model is of the ur5 size (N = {SYNTHETIC_N}, E = {SYNTHETIC_E}, \
             M = {SYNTHETIC_M}, {SYNTHETIC_JOINTS} joints) and board/src/size.rs builds the \
             image for N = {N}, E = {E}, M = {M}, {JOINTS} joints: give --model"
        )
        .into());
    }
    if options.recording.is_none() && M != SYNTHETIC_M {
        return Err(format!(
            "the synthetic recording has {SYNTHETIC_M} values a sample and the image's M is \
             {M} (board/src/size.rs): give --recording"
        )
        .into());
    }

    let (bytes, variance) = match &options.model {
        Some(path) => {
            let bytes = fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
            if let Some(why) = size_mismatch(path, &bytes) {
                return Err(why.into());
            }
            (bytes, None)
        }
        None => {
            let (bytes, variance) = synthetic_model(options.fusion, options.relaxation, RATE_HZ)?;
            (bytes, Some(variance))
        }
    };
    let (rows, latent) = match &options.recording {
        Some(path) => {
            let raw = fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
            if raw.is_empty() || raw.len() % (4 * M) != 0 {
                return Err(format!(
                    "{}: {} bytes, not a whole number of samples of {M} f32 (M in \
                     board/src/size.rs)",
                    path.display(),
                    raw.len()
                )
                .into());
            }
            let rows = raw
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            (rows, None)
        }
        None => {
            let (rows, latent) = synthetic_recording();
            (rows, Some(latent))
        }
    };
    let ticks = rows.len() / M;
    let Replay {
        commands: recorded,
        counters,
        phase,
    } = replay(&bytes, &rows, RATE_HZ)?;
    fs::create_dir_all(&dir)?;
    fs::write(dir.join("model.tdm"), &bytes)?;
    fs::write(dir.join("recording.f32"), le_bytes(&rows))?;
    fs::write(dir.join("expected.f32"), le_bytes(&recorded))?;
    println!(
        "model.tdm {} B, recording.f32 {} B, expected.f32 {} B in {}",
        bytes.len(),
        rows.len() * 4,
        recorded.len() * 4,
        dir.display()
    );
    print!(
        "replay: {} commands, {} updates, final phase {:.3}",
        counters.commands,
        counters.updates,
        phase.unwrap_or(f32::NAN)
    );
    // How well the loop tracks the truth, for the record (known for the synthetic recording).
    if let Some(latent) = latent {
        let sq: f64 = recorded
            .chunks_exact(JOINTS)
            .enumerate()
            .map(|(k, q)| {
                let truth = latent.values(2, k as f64 / (ticks - 1) as f64);
                q.iter()
                    .zip(truth)
                    .map(|(&a, b)| (f64::from(a) - b).powi(2))
                    .sum::<f64>()
            })
            .sum();
        print!(
            ", joint RMSE {:.4} rad",
            (sq / (ticks * JOINTS) as f64).sqrt()
        );
    }
    if let Some(variance) = variance {
        print!(", R {variance:?}");
    }
    println!();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The replay's loop runs at the rate it is given: a model trained at 100 Hz boots in a
    /// 100 Hz replay (make_assets had booted the loop at `Config::default()`'s 120 Hz whatever
    /// the image's RATE_HZ, and refused such a model).
    #[test]
    fn the_replay_runs_the_loop_at_the_images_rate() {
        let (model, _) = synthetic_model(Fusion::Diagonal, None, 100).unwrap();
        let (rows, _) = synthetic_recording();
        let replay = replay(&model, &rows[..30 * M], 100).unwrap();
        assert_eq!(replay.counters.commands, 30);
        assert_eq!(replay.commands.len(), 30 * JOINTS);
        let refused = super::replay(&model, &rows[..30 * M], 120).err().unwrap();
        // The rate refusal itself, not the words of the wrapper round any fault.
        assert!(
            refused.contains("model trained at 100 Hz, the loop runs at 120 Hz"),
            "{refused}"
        );
    }

    /// A model of another size is refused with every size that differs and the file to set
    /// them in (the boot had named only N).
    #[test]
    fn a_model_of_another_size_names_every_size_to_change() {
        let (mut model, _) = synthetic_model(Fusion::Diagonal, None, RATE_HZ).unwrap();
        let path = std::path::Path::new("iiwa.tdm");
        assert_eq!(size_mismatch(path, &model), None);
        // The header as a bigger f64 model has it: N and E at bytes 16..24, the scalar at 6;
        // the checksum (the last four bytes) made right again.
        let reseal = |model: &mut Vec<u8>| {
            let end = model.len() - 4;
            let crc = tandem_core::crc32(&model[..end]);
            model[end..].copy_from_slice(&crc.to_le_bytes());
        };
        model[16..20].copy_from_slice(&242u32.to_le_bytes());
        model[20..24].copy_from_slice(&120u32.to_le_bytes());
        reseal(&mut model);
        let why = size_mismatch(path, &model).unwrap();
        assert!(
            why.contains("set N = 242, E = 120 in board/src/size.rs"),
            "{why}"
        );
        assert!(
            why.contains("the model is N = 242, E = 120, M = 3"),
            "{why}"
        );
        model[6] = 8;
        reseal(&mut model);
        let why = size_mismatch(path, &model).unwrap();
        assert!(
            why.contains("it is f64, and the board runs f32 models"),
            "{why}"
        );
    }
}
