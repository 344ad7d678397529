//! # tandem-firmware-sim
//!
//! The firmware a robot controller board runs, written against four small hardware seams, and
//! the memory-backed hardware that replays a recording through it on the host, on a board or in
//! an instruction-set emulator.
//!
//! - **Seams:** a [`Clock`] that paces the loop, a [`Sensor`] that yields [`Sample`]s of the
//!   observed agent, an [`Actuator`] that takes the fused joint command, and a [`LogSink`] for
//!   the loop's [`Event`]s. Each trait's doc states its contract.
//! - **Loop:** [`Firmware::boot`] decodes a `.tdm` model into a caller-owned
//!   [`tandem_core::Storage`] (a `static` on a board: the ensemble never passes through the
//!   stack) and checks it against the actuator. Then every [`Firmware::tick`], at
//!   [`Config::rate_hz`] (120 Hz by default): wait for the deadline, move the sensor's new
//!   samples into a [`SampleQueue`] of `Q` samples (full: the oldest is dropped and counted),
//!   step the filter on the newest sample or predict only, and send the fused command.
//! - **Robustness:** a NaN or infinite sample, a dropped sample, a burst faster than the loop
//!   and a filter update that fails (S not positive definite, collapse, overflow) all keep the
//!   loop running, are counted in [`Counters`] and leave the ensemble as a predict-only tick
//!   would. (An update refused for overflow has drawn its perturbations before the check, so the
//!   random stream has moved on: the ticks after it differ from those after a missing sample.)
//!   A sensor silent for [`Config::silence_ticks`] ticks is reported ([`Event::SensorSilent`]);
//!   with [`Config::hold_when_silent`] the robot also stops until samples come again. A command
//!   the actuator does not take ([`ActuatorError`]) is counted and reported
//!   ([`Event::CommandFailed`]), and [`Config::stop_after_refused_commands`] in a row stop the
//!   robot ([`Event::StoppedAfterRefusals`]). A stop the actuator does not take is counted and reported ([`Event::StopFailed`])
//!   and asked for again every tick without a command until it is taken. The schedule is fixed
//!   at boot and a stall is caught up tick by tick ([`Firmware::tick`]). A model that does not
//!   decode, has other sizes than the firmware was built for, or was trained at another rate
//!   than [`Config::rate_hz`], leaves it in the safe state: [`Actuator::stop`] (until the
//!   drives take it), an [`Error`] with a numeric [`Error::code`], and no command ever.
//! - **Logging:** events go to a [`LogSink`]; [`FmtLog`] formats them through `defmt` (feature
//!   `defmt`, the board), `log` (feature `log`, the host) or nowhere. Nothing logs inside
//!   tandem-core's step.
//! - **Replay:** [`replay`] holds a [`replay::ManualClock`], a [`replay::ReplaySensor`] with
//!   seeded drops, jitter and noise, a [`replay::RecordingActuator`] and a
//!   [`replay::RecordingLog`]; all `no_std`, on borrowed slices, so the board image uses them to
//!   replay its recording from flash.
//!
//! ## Embedding
//!
//! What a firmware of one's own (not `board/`) needs to know of the loop:
//!
//! - **A model in a flash partition** larger than it (its erased rest reads 0xFF) is refused
//!   whole ([`tandem_core::Error::Trailing`]: bytes after the model's end). Boot on its own
//!   bytes: `Firmware::boot(tandem_core::model::within(PARTITION)?, …)`.
//! - **Glitches.** A model trained without `[filter] gate` (the shipped configs' default) takes
//!   every finite sample in full: one tracker frame 1000 m off moved a `ur5` command to 37.6
//!   rad. For a robot, train with a gate (e.g. `gate = 100`, `host/CONFIG.md`) so such samples
//!   are outliers, and clamp commands to the joints' range in [`Actuator::command`].
//! - **Partial samples.** A sample with any NaN or infinite value is predicted over as a whole
//!   ([`Sample::values`]); the loop has no partial update (tandem-core's
//!   [`tandem_core::Filter::step_partial`] has one, for a loop of one's own).
//! - **Freshness.** The loop steps on the newest sample since the last tick without reading
//!   its [`Sample::time_us`]: a sensor drops stale samples itself.
//! - **Units** are those of the training demos: metres in, radians out for the shipped
//!   datasets.
//! - **Panics.** Nothing here or in tandem-core panics on any input, and the board's image,
//!   built with `opt-level = "s"` and fat LTO, links no panic path (`board/size.sh
//!   --deny-panics` checks it). Another profile may keep a bounds check the optimiser there
//!   proves unreachable: a `--deny-panics` of one's own holds for the board's profile.
//! - **Dependencies.** `tandem_core::heapless`, `tandem_core::nalgebra` and
//!   `tandem_core::rand_core` are the versions its API uses (a `Layout`'s spaces are a
//!   `heapless::Vec`).
//!
//! ## Sizes
//!
//! | name | meaning |
//! |---|---|
//! | `N` | state length of one member, as in tandem-core |
//! | `E` | ensemble size (members) |
//! | `M` | observed dofs per sample |
//! | `Q` | capacity of the sample queue between the sensor and the loop (4 by default) |
//! | `J` | joints of a [`replay::RecordingActuator`] ([`Actuator::JOINTS`]) |
//!
//! ## A replay
//!
//! ```
//! use tandem_core::Storage;
//! use tandem_firmware_sim::{
//!     replay::{ManualClock, RecordingActuator, ReplaySensor, Rows},
//!     Config, Devices, Firmware,
//! };
//!
//! let model = include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/../board/assets/model.tdm"));
//! let recording =
//!     include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/../board/assets/recording.f32"));
//! // 29 KB: on the heap here, in a `static` on a board.
//! let mut storage = Box::new(Storage::<f32, 158, 45, 3>::new());
//! let mut commands = vec![0.0f32; 6 * 400];
//! let sensor = ReplaySensor::<3>::new(Rows::LittleEndian(recording), 120);
//! let ticks = sensor.rows() as u32;
//! let mut devices = Devices {
//!     clock: ManualClock::new(),
//!     sensor,
//!     actuator: RecordingActuator::<6>::new(&mut commands),
//!     log: (),
//! };
//! let mut firmware: Firmware<158, 45, 3> =
//!     Firmware::boot(model, &mut storage, Config::default(), &mut devices);
//! assert_eq!(firmware.fault(), None);
//! firmware.run(&mut devices, ticks);
//! assert_eq!(devices.actuator.commands(), ticks);
//! assert_eq!(firmware.counters().updates, ticks);
//! ```
//!
//! ## Your own hardware
//!
//! On a controller the four seams are the board's timer, the link to the tracker, the joint
//! drives and a log. A sketch, compiled with the tests: a clock over a free-running 32-bit
//! microsecond counter (a timer peripheral; widened to 64 bits across wraps), a sensor fed by
//! the receive interrupt through a [`heapless::spsc`]-style queue (here a plain one), and an
//! actuator that queues each command for the drives and holds on [`Actuator::stop`]. The
//! model is `include_bytes!` in flash and the storage a `static` (see `board/src/main.rs`,
//! which uses `static_cell` to take it without `unsafe`).
//!
//! ```
//! use tandem_core::{Estimate, Storage};
//! use tandem_firmware_sim::{
//!     Actuator, ActuatorError, Clock, Config, Devices, Firmware, Sample, Sensor,
//! };
//!
//! /// A free-running µs counter (on a board: read the timer's count register).
//! struct Timer {
//!     high: u64,
//!     last: u32,
//!     counter: fn() -> u32,
//! }
//! impl Clock for Timer {
//!     fn now_us(&mut self) -> u64 {
//!         let now = (self.counter)();
//!         if now < self.last {
//!             self.high += 1 << 32; // the counter wrapped
//!         }
//!         self.last = now;
//!         self.high | u64::from(now)
//!     }
//!     fn wait_until(&mut self, deadline_us: u64) {
//!         while self.now_us() < deadline_us {
//!             // on a board: `cortex_m::asm::wfi()` with the timer's compare interrupt armed
//!         }
//!     }
//! }
//!
//! /// Frames the receive interrupt has parsed, oldest first (on a board: the consumer half of
//! /// a lock-free queue the interrupt handler produces into).
//! struct Tracker<'q> {
//!     frames: &'q mut heapless::Deque<Sample<3>, 8>,
//! }
//! impl Sensor<3> for Tracker<'_> {
//!     fn poll(&mut self, now_us: u64) -> Option<Sample<3>> {
//!         match self.frames.front() {
//!             Some(s) if s.time_us <= now_us => self.frames.pop_front(),
//!             _ => None,
//!         }
//!     }
//! }
//!
//! /// Six joint drives (on a board: one position target per drive on CAN or EtherCAT).
//! struct Drives {
//!     targets: [f32; 6],
//!     holding: bool,
//! }
//! impl Actuator for Drives {
//!     const JOINTS: usize = 6;
//!     fn command(&mut self, command: &Estimate<f32>) -> Result<(), ActuatorError> {
//!         // A driver would return its bus or drive error here: ActuatorError(code).
//!         self.targets.copy_from_slice(command.mean());
//!         self.holding = false;
//!         Ok(())
//!     }
//!     fn stop(&mut self) -> Result<(), ActuatorError> {
//!         // As `command`: the driver's error when the drives did not take the stop.
//!         self.holding = true;
//!         Ok(())
//!     }
//! }
//!
//! static MODEL: &[u8] =
//!     include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/../board/assets/model.tdm"));
//! // A `static` on a board; on the heap in this test.
//! let mut storage = Box::new(Storage::<f32, 158, 45, 3>::new());
//! let mut frames = heapless::Deque::new();
//! frames
//!     .push_back(Sample { time_us: 1_000, values: [-0.45, -0.30, 0.20] })
//!     .unwrap();
//! static COUNT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
//! // A counter that runs 1000 µs per read, so that the test does not wait.
//! let counter = || COUNT.fetch_add(1_000, std::sync::atomic::Ordering::Relaxed);
//! let mut devices = Devices {
//!     clock: Timer { high: 0, last: 0, counter },
//!     sensor: Tracker { frames: &mut frames },
//!     actuator: Drives { targets: [0.0; 6], holding: true },
//!     log: (),
//! };
//! let mut firmware: Firmware<158, 45, 3> =
//!     Firmware::boot(MODEL, &mut storage, Config::default(), &mut devices);
//! assert_eq!(firmware.fault(), None); // else the drives hold and `fault_code()` says why
//! for _ in 0..3 {
//!     // on a board: `loop { firmware.tick(&mut devices); }`
//!     firmware.tick(&mut devices);
//! }
//! assert!(!devices.actuator.holding);
//! assert_eq!(firmware.counters().updates, 1); // the one frame; the other ticks predicted
//! ```
#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

#[macro_use]
mod fmt;

mod actuator;
mod clock;
mod error;
mod event;
mod firmware;
mod queue;
pub mod replay;
mod sensor;

pub use actuator::{Actuator, ActuatorError};
pub use clock::Clock;
pub use error::Error;
pub use event::{Event, FmtLog, LogSink};
pub use firmware::{rate_fits, BoardFilter, Config, Counters, Devices, Firmware};
pub use queue::SampleQueue;
pub use sensor::{Sample, Sensor};
