//! Replaying a held-out demo through the firmware loop of `tandem-firmware-sim`, exactly as the
//! board runs it (f32, fixed storage, 120 Hz ticks), and comparing with the host filter.

use crate::{eval::streams, infer, train::train, Config, Demo, Error, HostFilter, Result};
use std::fmt::Write as _;
use tandem_core::Storage;
use tandem_firmware_sim::{
    replay::{ManualClock, RecordingActuator, RecordingLog, ReplaySensor, Rows},
    Config as LoopConfig, Devices, Firmware,
};

/// State length of the `ur5` reference model (DESIGN.md §8).
pub const UR5_N: usize = 158;
/// Ensemble size of the `ur5` reference model.
pub const UR5_E: usize = 45;
/// Observed dofs of the `ur5` reference model.
pub const UR5_M: usize = 3;
/// Joints of the UR5.
pub const UR5_JOINTS: usize = 6;

/// What one firmware replay gave.
#[derive(Debug, Clone)]
pub struct Replay {
    /// Commands sent, JOINTS per tick.
    pub commands: Vec<f32>,
    /// The same steps on the host filter (f32, vectors), fused joint means.
    pub host: Vec<f32>,
    /// The demo's true joints, JOINTS per sample.
    pub truth: Vec<f64>,
    /// Ticks with a command.
    pub sent: u32,
    /// The firmware's fault code (0: none).
    pub fault: u16,
}

impl Replay {
    /// Whether every firmware command equals the host filter's, bit for bit.
    pub fn bit_identical(&self) -> bool {
        self.commands.len() == self.host.len()
            && self
                .commands
                .iter()
                .zip(&self.host)
                .all(|(a, b)| a.to_bits() == b.to_bits())
    }

    /// Mean absolute joint error of the firmware commands (radians).
    pub fn joint_mae(&self) -> f64 {
        let n = self.commands.len().min(self.truth.len()).max(1);
        self.commands
            .iter()
            .zip(&self.truth)
            .map(|(c, t)| (f64::from(*c) - t).abs())
            .sum::<f64>()
            / n as f64
    }
}

/// Boots the firmware loop on `model_bytes` (a `ur5`-size f32 model) and replays `demo`'s
/// observed columns at 120 Hz; also runs the host filter on the same rows.
///
/// # Errors
/// Reading or model errors; [`Error::Step`] for a malformed row, [`Error::Range`] for a number
/// the f32 filter cannot hold. A model of another size than
/// `ur5` boots to a fault code (in [`Replay::fault`]), not an error.
pub fn replay(model_bytes: &[u8], config: &Config, demo: &Demo) -> Result<Replay> {
    /// The firmware loop's whole-Hz rate nearest the config's (29.97 Hz runs at 30, within the
    /// 1 % the boot check allows; a truncation to 29 would be refused).
    fn loop_hz(rate_hz: f64) -> u32 {
        rate_hz.round() as u32
    }
    let s = streams(demo, config)?;
    let rows: Vec<f32> = s.observed.iter().flatten().map(|&v| v as f32).collect();
    let ticks = s.observed.len() as u32;
    let mut out = vec![0.0f32; UR5_JOINTS * ticks as usize];
    let mut storage = Box::new(Storage::<f32, UR5_N, UR5_E, UR5_M>::new());
    let mut devices = Devices {
        clock: ManualClock::new(),
        sensor: ReplaySensor::<UR5_M>::new(Rows::Values(&rows), loop_hz(config.rate_hz)),
        actuator: RecordingActuator::<UR5_JOINTS>::new(&mut out),
        log: RecordingLog::<16>::new(),
    };
    let loop_config = LoopConfig {
        rate_hz: loop_hz(config.rate_hz),
        ..LoopConfig::default()
    };
    let mut firmware: Firmware<UR5_N, UR5_E, UR5_M> =
        Firmware::boot(model_bytes, &mut storage, loop_config, &mut devices);
    firmware.run(&mut devices, ticks);
    let fault = firmware.fault_code();
    let sent = devices.actuator.commands();
    let commands = devices.actuator.recorded().to_vec();

    let file =
        crate::ModelFile::from_bytes(model_bytes.to_vec(), std::path::Path::new("<demo model>"))?;
    let mut host: HostFilter<f32> = file.filter(std::path::Path::new("<demo model>"))?;
    // As the firmware does, a refused update leaves the predict-only estimate standing.
    let host_commands = infer::run(&mut host, &s.observed, std::path::Path::new(&demo.name))?
        .iter()
        .flat_map(|out| out.fused.mean().to_vec())
        .collect();
    let truth = s.joint.unwrap_or_default().into_iter().flatten().collect();
    Ok(Replay {
        commands,
        host: host_commands,
        truth,
        sent,
        fault,
    })
}

/// Trains on `train`, replays the first of `test` through the firmware loop, and describes the
/// result for the table and the report.
///
/// # Errors
/// Training or replay errors.
pub fn replay_report(config: &Config, train_demos: &[Demo], test: &[Demo]) -> Result<String> {
    let demo = test.first().ok_or(Error::NoTestDemos)?;
    let model = train(train_demos, config)?;
    let bytes = model.to_bytes::<f32>()?;
    let r = replay(&bytes, config, demo)?;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\nfirmware replay of held-out demo `{}` ({} ticks at {} Hz): {} commands, fault code {:#06x}, joint MAE {:.4} rad, {} the host filter",
        demo.name,
        demo.len(),
        config.rate_hz,
        r.sent,
        r.fault,
        r.joint_mae(),
        if r.bit_identical() { "bit-identical to" } else { "DIFFERS from" }
    );
    Ok(s)
}
