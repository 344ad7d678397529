//! What the firmware tests share: the board's assets and one replay.
#![allow(dead_code)]

use tandem_core::Storage;
use tandem_firmware_sim::{
    replay::{ManualClock, RecordingActuator, RecordingLog, ReplaySensor, Rows},
    Clock, Config, Counters, Devices, Error, Event, Firmware, Sample, Sensor,
};

pub const N: usize = 158;
pub const E: usize = 45;
pub const M: usize = 3;
pub const JOINTS: usize = 6;
pub const RATE_HZ: u32 = 120;

pub const MODEL: &[u8] = include_bytes!("../../../board/assets/model.tdm");
pub const RECORDING: &[u8] = include_bytes!("../../../board/assets/recording.f32");
pub const EXPECTED: &[u8] = include_bytes!("../../../board/assets/expected.f32");

pub type Storage158 = Storage<f32, N, E, M>;

/// Little-endian `f32` values of an asset.
pub fn values(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

/// The recording's rows, flattened.
pub fn recording() -> Vec<f32> {
    values(RECORDING)
}

/// Rows in the recording.
pub fn recording_len() -> usize {
    RECORDING.len() / (4 * M)
}

/// What one replay left behind.
#[derive(Debug)]
pub struct Run {
    pub commands: Vec<f32>,
    pub received: u32,
    pub lost: u32,
    pub stops: u32,
    pub counters: Counters,
    pub fault: Option<Error>,
    pub code: u16,
    pub ensemble: Vec<f32>,
    pub events: Vec<Event>,
    pub dropped_by_sensor: u32,
}

impl Run {
    /// The commands' bits, for exact comparisons (NaN-safe).
    pub fn command_bits(&self) -> Vec<u32> {
        self.commands.iter().map(|v| v.to_bits()).collect()
    }

    /// The final ensemble's bits.
    pub fn ensemble_bits(&self) -> Vec<u32> {
        self.ensemble.iter().map(|v| v.to_bits()).collect()
    }
}

/// Boots `model` and runs `ticks` ticks of `sensor` through the loop, on `clock`.
pub fn replay_on<C: Clock>(
    model: &[u8],
    storage: &mut Storage158,
    clock: C,
    sensor: ReplaySensor<'_, M>,
    ticks: u32,
) -> Run {
    let mut out = vec![0.0f32; JOINTS * ticks as usize];
    let mut devices = Devices {
        clock,
        sensor,
        actuator: RecordingActuator::<JOINTS>::new(&mut out),
        log: RecordingLog::<64>::new(),
    };
    let mut firmware: Firmware<N, E, M> =
        Firmware::boot(model, storage, Config::default(), &mut devices);
    firmware.run(&mut devices, ticks);
    let Devices {
        sensor,
        actuator,
        log,
        ..
    } = &devices;
    Run {
        commands: actuator.recorded().to_vec(),
        received: actuator.commands(),
        lost: actuator.lost(),
        stops: actuator.stops(),
        counters: *firmware.counters(),
        fault: firmware.fault(),
        code: firmware.fault_code(),
        ensemble: firmware
            .filter()
            .map(|f| f.ensemble().to_vec())
            .unwrap_or_default(),
        events: log.events().to_vec(),
        dropped_by_sensor: sensor.dropped(),
    }
}

/// As [`replay_on`], on a fresh storage and a [`ManualClock`].
pub fn replay(model: &[u8], sensor: ReplaySensor<'_, M>, ticks: u32) -> Run {
    let mut storage = Box::new(Storage158::new());
    replay_on(model, &mut storage, ManualClock::new(), sensor, ticks)
}

/// The recording, with every sample received in `[from, to)` µs thrown away: a tracker that
/// died and came back.
pub struct Gap<'a> {
    pub inner: ReplaySensor<'a, M>,
    pub from: u64,
    pub to: u64,
}

impl Sensor<M> for Gap<'_> {
    fn poll(&mut self, now_us: u64) -> Option<Sample<M>> {
        loop {
            let s = self.inner.poll(now_us)?;
            if !(self.from..self.to).contains(&s.time_us) {
                return Some(s);
            }
        }
    }
}

/// Tick k takes the sample received at (k + ½)/rate: a gap of these µs covers samples
/// 60 ..= 259, so the sensor is silent (120 ticks, the default) at tick 179.
pub const GAP: (u64, u64) = (60 * 8_333 + 4_000, 260 * 8_333);

/// A replay of rows (flattened) at the recording's rate.
pub fn sensor(rows: &[f32]) -> ReplaySensor<'_, M> {
    ReplaySensor::new(Rows::Values(rows), RATE_HZ)
}

/// A [`ManualClock`] that stalls `us` once, after its `at`-th wait (none for 0): a tick that
/// ran long (a flash write, a debugger), while the sensor went on receiving.
#[derive(Clone, Copy, Debug)]
pub struct Stall {
    inner: ManualClock,
    waits: u32,
    at: u32,
    us: u64,
}

impl Stall {
    pub fn after(at: u32, us: u64) -> Self {
        Self {
            inner: ManualClock::new(),
            waits: 0,
            at,
            us,
        }
    }
}

impl Clock for Stall {
    fn now_us(&mut self) -> u64 {
        self.inner.now_us()
    }
    fn wait_until(&mut self, deadline_us: u64) {
        self.inner.wait_until(deadline_us);
        self.waits += 1;
        if self.waits == self.at {
            self.inner.advance(self.us);
        }
    }
}
