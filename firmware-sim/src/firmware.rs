//! The control loop: boot from a model file, then one fixed-rate tick after another.

use crate::{Actuator, ActuatorError, Clock, Error, Event, LogSink, SampleQueue, Sensor};
use tandem_core::{Filter, Output, Status, Storage};

/// The loop's settings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Config {
    /// Control rate (Hz), 120 by default; 0 is taken as 1. The model's phase velocity is per
    /// tick, so it must be the rate the demonstrations were recorded at: a model that says its
    /// rate ([`tandem_core::Params::rate_millihertz`]) and is more than 1 % off this one is
    /// refused at boot ([`Error::Rate`]).
    pub rate_hz: u32,
    /// Most samples taken from the sensor in one tick: a guard against a sensor that never
    /// runs dry. Samples beyond it wait for the next tick. 0 is taken as 1.
    pub max_polls: u16,
    /// How long, in tick periods, the sensor may give no usable sample (none, or one with a
    /// NaN or an infinity) before it counts as silent: [`Event::SensorSilent`] once per such
    /// stretch. 0 never. Measured on the clock from the tick that took the last usable sample,
    /// so the ticks a stall of the loop catches up back to back do not count as silence.
    /// Through a short gap (an occlusion) the filter predicts the partner on, as the paper's
    /// does; a sensor that has died would otherwise go unnoticed while the robot plays the rest
    /// of the motion.
    pub silence_ticks: u32,
    /// Whether a silent sensor also stops the robot: [`Actuator::stop`] (once, or every held
    /// tick until the drives take it), then no command (each tick counted in
    /// [`Counters::held`]) until a usable sample comes again. The filter predicts on meanwhile.
    pub hold_when_silent: bool,
    /// After how many commands in a row the actuator did not take ([`Actuator::command`]
    /// returned an error) the robot is stopped ([`Actuator::stop`], once a stretch); 0 never.
    /// A tick that sends no command (a hold) ends the stretch. The loop commands again every
    /// tick, so drives that take a command again are driven again. Whatever this is, a refused
    /// tick asks again for a stop the drives have not taken yet (from a hold, say).
    pub stop_after_refused_commands: u16,
}

impl Config {
    /// 120 Hz, at most 64 samples polled a tick; the sensor silent after 120 ticks (1 s at
    /// 120 Hz) without a usable sample, reported and not held; the robot stopped after 3
    /// refused commands in a row (25 ms at 120 Hz).
    pub const DEFAULT: Self = Self {
        rate_hz: 120,
        max_polls: 64,
        silence_ticks: 120,
        hold_when_silent: false,
        stop_after_refused_commands: 3,
    };

    /// Offset of tick `k`'s deadline from boot (µs): tick k is due (k + 1)/rate after boot.
    /// Computed from k, not summed, so an inexact period (8333⅓ µs at 120 Hz) does not drift.
    /// (k + 1)·10⁶ stops at `u64::MAX`, which takes 4,870 years at 120 Hz (213 days at 1 MHz,
    /// a rate no step keeps up with).
    pub fn deadline_us(&self, k: u64) -> u64 {
        k.saturating_add(1).saturating_mul(1_000_000) / u64::from(self.rate_hz.max(1))
    }
}

impl Default for Config {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The hardware the loop runs on: one implementation of each seam.
#[derive(Debug)]
pub struct Devices<C, S, A, L> {
    /// Paces the loop.
    pub clock: C,
    /// Measures the observed agent.
    pub sensor: S,
    /// Drives the joints.
    pub actuator: A,
    /// Takes the loop's events.
    pub log: L,
}

/// What the loop has counted since boot. In a running loop every sample that enters the queue
/// ends in exactly one of `overruns`, `stale`, `updates`, `outliers`, `non_finite` or `rejected`,
/// and every tick either took a sample or is `missing`. In the safe state only `ticks`,
/// `received`, `overruns` and `late` move (and `stop_errors` while the drives refuse the stop):
/// samples are drained and discarded. Each counter
/// stops at `u32::MAX` (49.7 days of a 1 kHz sensor's samples) rather than wrap.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Counters {
    /// Ticks run, in the safe state too.
    pub ticks: u32,
    /// Commands sent to the actuator.
    pub commands: u32,
    /// Samples taken from the sensor into the queue.
    pub received: u32,
    /// Samples dropped because the queue was full.
    pub overruns: u32,
    /// Samples superseded by a newer one before a tick took them.
    pub stale: u32,
    /// Samples the filter updated on.
    pub updates: u32,
    /// Samples the filter's innovation gate rejected.
    pub outliers: u32,
    /// Samples with a NaN or an infinity.
    pub non_finite: u32,
    /// Samples whose update the filter skipped ([`Event::Rejected`]).
    pub rejected: u32,
    /// Ticks without a sample: predict only.
    pub missing: u32,
    /// Ticks without a command, the actuator asked to stop: the estimate was not finite, or the
    /// sensor was silent with [`Config::hold_when_silent`].
    pub held: u32,
    /// Ticks that started after the next one was due.
    pub late: u32,
    /// Commands the actuator did not take ([`Event::CommandFailed`]); not in `commands`.
    pub command_errors: u32,
    /// Stops the actuator did not take ([`Event::StopFailed`]); each is asked for again by the
    /// next tick that sends no command (a refused model's stop at boot: by tick 0).
    pub stop_errors: u32,
}

impl Counters {
    /// The counters as words, in field order (for a status block an emulator or debugger reads).
    pub fn to_words(&self) -> [u32; 14] {
        [
            self.ticks,
            self.commands,
            self.received,
            self.overruns,
            self.stale,
            self.updates,
            self.outliers,
            self.non_finite,
            self.rejected,
            self.missing,
            self.held,
            self.late,
            self.command_errors,
            self.stop_errors,
        ]
    }
}

/// The filter the firmware runs: `f32`, in fixed storage, on tandem-core's default RNG.
pub type BoardFilter<'s, const N: usize, const E: usize, const M: usize> =
    Filter<f32, &'s mut Storage<f32, N, E, M>>;

/// The firmware: a filter decoded into fixed storage at boot, the sample queue, the schedule
/// and the counters.
///
/// `N`, `E`, `M` are the state length, ensemble size and observed dofs it is built for
/// (tandem-core's crate docs); `Q` is the sample queue's capacity. A model of other sizes, or
/// whose joint count is not the actuator's, leaves it in the safe state: it keeps ticking,
/// draining the sensor and counting, and never commands the actuator.
#[derive(Debug)]
pub struct Firmware<'s, const N: usize, const E: usize, const M: usize, const Q: usize = 4> {
    filter: Result<BoardFilter<'s, N, E, M>, Error>,
    queue: SampleQueue<M, Q>,
    config: Config,
    counters: Counters,
    boot_us: u64,
    /// Ticks since boot, for the schedule ([`Counters::ticks`] stops at `u32::MAX`).
    tick: u64,
    /// Ticks in a row without a usable sample.
    silent_for: u32,
    /// When the last tick with a usable sample ran (boot before the first).
    heard_us: u64,
    /// Whether the current silence has been reported.
    silence_reported: bool,
    /// Whether a non-finite sample has been reported since the last finite one.
    non_finite_reported: bool,
    /// Commands in a row the actuator did not take.
    refused_for: u32,
    /// Whether the last stop asked for was not taken (and no command has been since): each
    /// tick that sends no command asks for it again.
    stop_pending: bool,
}

/// `n` + 1, stopping at `u32::MAX`.
fn bump(n: &mut u32) {
    *n = n.saturating_add(1);
}

impl<'s, const N: usize, const E: usize, const M: usize, const Q: usize> Firmware<'s, N, E, M, Q> {
    /// Decodes `model` into `storage` and starts the filter; the first tick is due one period
    /// later. A refused model stops the actuator, reports [`Event::Fault`] and leaves the
    /// firmware in the safe state ([`Firmware::fault`]).
    pub fn boot<C, S, A, L>(
        model: &[u8],
        storage: &'s mut Storage<f32, N, E, M>,
        config: Config,
        devices: &mut Devices<C, S, A, L>,
    ) -> Self
    where
        C: Clock,
        S: Sensor<M>,
        A: Actuator,
        L: LogSink,
    {
        let boot_us = devices.clock.now_us();
        let filter = start::<N, E, M>(model, storage, A::JOINTS, config.rate_hz);
        let mut firmware = Self {
            filter,
            queue: SampleQueue::new(),
            config,
            counters: Counters::default(),
            boot_us,
            tick: 0,
            silent_for: 0,
            heard_us: boot_us,
            silence_reported: false,
            non_finite_reported: false,
            refused_for: 0,
            stop_pending: false,
        };
        match &firmware.filter {
            Ok(f) => devices.log.event(&Event::Booted {
                n: f.state_len() as u16,
                e: f.members_len() as u16,
                m: f.observed_len() as u16,
            }),
            Err(e) => {
                let e = *e;
                // Reported as tick 0's, the first the loop runs.
                firmware.stop(0, devices);
                devices.log.event(&Event::Fault(e));
            }
        }
        firmware
    }

    /// One control tick: wait for its deadline, move the sensor's new samples into the queue,
    /// step the filter on the newest (or predict only), and send the fused joint command.
    /// Returns the outputs whose fused estimate was sent; `None` in the safe state, or when the
    /// estimate was not finite or the sensor silent with [`Config::hold_when_silent`] (the
    /// actuator was asked to stop instead).
    ///
    /// The schedule is fixed at boot: tick k is due (k + 1)/rate after it. A tick that starts
    /// after the next one was due is counted `late`, and the ticks a stall has passed over run
    /// back to back, each predicting and commanding, until the loop is on time again: after a
    /// 1 s stall at 120 Hz, 120 ticks run at once and the phase catches up with the partner
    /// (their commands reach the actuator in a burst; the last is the current one).
    pub fn tick<C, S, A, L>(&mut self, devices: &mut Devices<C, S, A, L>) -> Option<Output<f32>>
    where
        C: Clock,
        S: Sensor<M>,
        A: Actuator,
        L: LogSink,
    {
        let at = self.tick;
        self.tick = at.saturating_add(1);
        // Events name the tick by a u32: the last one past 2³² ticks (414 days at 120 Hz).
        let k = u32::try_from(at).unwrap_or(u32::MAX);
        bump(&mut self.counters.ticks);
        let deadline = self.boot_us.saturating_add(self.config.deadline_us(at));
        let next = self
            .boot_us
            .saturating_add(self.config.deadline_us(at.saturating_add(1)));
        devices.clock.wait_until(deadline);
        let now = devices.clock.now_us();
        if now >= next {
            bump(&mut self.counters.late);
            devices.log.event(&Event::Late { tick: k });
        }
        self.ingest(k, now, devices);
        let (sample, stale) = self.queue.take_latest();
        let Ok(filter) = &mut self.filter else {
            // The safe state: no command, a stop the drives refused asked for again.
            if self.stop_pending {
                self.stop(k, devices);
            }
            return None;
        };
        let counters = &mut self.counters;
        counters.stale = counters.stale.saturating_add(stale as u32);
        let mut usable = sample.is_some();
        let result = match sample {
            None => {
                bump(&mut counters.missing);
                filter.step(None)
            }
            Some(sample) => match filter.step(Some(&sample.values)) {
                // The filter left the state untouched: predict as for a missing sample.
                Err(tandem_core::Error::NonFinite { dof }) => {
                    usable = false;
                    bump(&mut counters.non_finite);
                    // The first of a stretch (a dropout is many ticks; each is counted).
                    if !self.non_finite_reported {
                        devices.log.event(&Event::NonFinite { tick: k, dof });
                        self.non_finite_reported = true;
                    }
                    filter.step(None)
                }
                other => {
                    self.non_finite_reported = false;
                    other
                }
            },
        };
        let output = match result {
            Ok(output) => {
                match output.status {
                    Status::Accepted | Status::Partial => bump(&mut counters.updates),
                    Status::Outlier => bump(&mut counters.outliers),
                    Status::Missing => {}
                }
                output
            }
            // The predict step was applied, the update skipped; the outputs still stand.
            Err(error) => {
                bump(&mut counters.rejected);
                devices.log.event(&Event::Rejected { tick: k, error });
                filter.estimate(Status::Missing, 0.0)
            }
        };
        if usable {
            (self.silent_for, self.heard_us, self.silence_reported) = (0, now, false);
        } else {
            self.silent_for = self.silent_for.saturating_add(1);
            if self.config.silence_ticks > 0 && self.silent(k, now, devices) {
                return None;
            }
        }
        let fused = &output.fused;
        if fused
            .mean()
            .iter()
            .chain(fused.var())
            .all(|v| v.is_finite())
        {
            match devices.actuator.command(fused) {
                Ok(()) => {
                    bump(&mut self.counters.commands);
                    (self.refused_for, self.stop_pending) = (0, false);
                    Some(output)
                }
                Err(error) => {
                    self.refused(k, error, devices);
                    None
                }
            }
        } else {
            bump(&mut self.counters.held);
            self.refused_for = 0;
            self.stop(k, devices);
            devices.log.event(&Event::Held { tick: k });
            None
        }
    }

    /// Stops the robot: a stop the actuator did not take is counted, the first of a stretch
    /// reported, and asked for again by every tick that sends no command until one is taken.
    #[cold]
    #[inline(never)]
    fn stop<C, S, A: Actuator, L: LogSink>(
        &mut self,
        tick: u32,
        devices: &mut Devices<C, S, A, L>,
    ) {
        match devices.actuator.stop() {
            Ok(()) => self.stop_pending = false,
            Err(error) => {
                bump(&mut self.counters.stop_errors);
                if !self.stop_pending {
                    devices.log.event(&Event::StopFailed {
                        tick,
                        code: error.0,
                    });
                }
                self.stop_pending = true;
            }
        }
    }

    /// A tick without a usable sample at `now`: once [`Config::silence_ticks`] periods have
    /// passed since the last usable one, the event (once a stretch) and, with
    /// [`Config::hold_when_silent`], the stop (once, or until the drives take it), the end of a
    /// stretch of refused commands and the count of every tick held. Whether
    /// to send no command.
    #[cold]
    #[inline(never)]
    fn silent<C, S, A: Actuator, L: LogSink>(
        &mut self,
        tick: u32,
        now: u64,
        devices: &mut Devices<C, S, A, L>,
    ) -> bool {
        let limit = u64::from(self.config.silence_ticks);
        let period_us = self.config.deadline_us(limit.saturating_sub(1));
        if now.saturating_sub(self.heard_us) < period_us {
            return false;
        }
        let first = !self.silence_reported;
        if first {
            self.silence_reported = true;
            devices.log.event(&Event::SensorSilent {
                tick,
                ticks: self.silent_for,
            });
        }
        if !self.config.hold_when_silent {
            return false;
        }
        bump(&mut self.counters.held);
        self.refused_for = 0;
        if first || self.stop_pending {
            self.stop(tick, devices);
        }
        true
    }

    /// A command the actuator did not take: counted, the first of a stretch reported, and the
    /// robot stopped once the stretch reaches [`Config::stop_after_refused_commands`].
    #[cold]
    #[inline(never)]
    fn refused<C, S, A: Actuator, L: LogSink>(
        &mut self,
        tick: u32,
        error: ActuatorError,
        devices: &mut Devices<C, S, A, L>,
    ) {
        bump(&mut self.counters.command_errors);
        bump(&mut self.refused_for);
        if self.refused_for == 1 {
            devices.log.event(&Event::CommandFailed {
                tick,
                code: error.0,
            });
        }
        let limit = self.config.stop_after_refused_commands;
        let reached = u32::from(limit) == self.refused_for;
        if reached {
            devices.log.event(&Event::StoppedAfterRefusals {
                tick,
                refused: limit,
            });
        }
        if reached || self.stop_pending {
            self.stop(tick, devices);
        }
    }

    /// Runs `ticks` ticks.
    pub fn run<C, S, A, L>(&mut self, devices: &mut Devices<C, S, A, L>, ticks: u32)
    where
        C: Clock,
        S: Sensor<M>,
        A: Actuator,
        L: LogSink,
    {
        for _ in 0..ticks {
            self.tick(devices);
        }
    }

    /// Why the firmware is in the safe state, if it is.
    pub fn fault(&self) -> Option<Error> {
        self.filter.as_ref().err().copied()
    }

    /// [`Error::code`] of the fault, 0 when running.
    pub fn fault_code(&self) -> u16 {
        self.fault().map_or(0, |e| e.code())
    }

    /// The running filter (`None` in the safe state).
    pub fn filter(&self) -> Option<&BoardFilter<'s, N, E, M>> {
        self.filter.as_ref().ok()
    }

    /// What the loop has counted since boot.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// The settings it runs with.
    pub fn config(&self) -> &Config {
        &self.config
    }

    fn ingest<C, S: Sensor<M>, A, L: LogSink>(
        &mut self,
        tick: u32,
        now: u64,
        devices: &mut Devices<C, S, A, L>,
    ) {
        for _ in 0..self.config.max_polls.max(1) {
            let Some(sample) = devices.sensor.poll(now) else {
                break;
            };
            bump(&mut self.counters.received);
            if self.queue.push(sample).is_err() {
                bump(&mut self.counters.overruns);
                devices.log.event(&Event::Overrun { tick });
            }
        }
    }
}

/// Decodes the model and checks it against the actuator.
fn start<'s, const N: usize, const E: usize, const M: usize>(
    model: &[u8],
    storage: &'s mut Storage<f32, N, E, M>,
    joints: usize,
    rate_hz: u32,
) -> Result<BoardFilter<'s, N, E, M>, Error> {
    let filter: Filter<f32, _> = Filter::from_model(model, storage)?;
    let layout = filter.layout();
    let found = layout
        .joint()
        .and_then(|g| layout.spaces.get(g))
        .map_or(0, |s| usize::from(s.dofs));
    if found != joints {
        return Err(Error::Joints {
            expected: joints.min(usize::from(u16::MAX)) as u16,
            found: found as u16,
        });
    }
    if let Some(trained) = filter.params().rate_millihertz {
        if !rate_fits(trained, rate_hz) {
            return Err(Error::Rate {
                model_millihertz: trained,
                loop_hz: rate_hz.max(1),
            });
        }
    }
    Ok(filter)
}

/// Whether a model trained on demos at `model_millihertz` runs in a loop at `loop_hz` (as
/// [`Config::rate_hz`] takes it: 0 as 1): within 1 % of the loop's rate, what [`Firmware::boot`]
/// requires ([`Error::Rate`]).
pub fn rate_fits(model_millihertz: u32, loop_hz: u32) -> bool {
    let at = u64::from(loop_hz.max(1)) * 1000;
    u64::from(model_millihertz).abs_diff(at) * 100 <= at
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::{
        replay::{ManualClock, RecordingActuator},
        Sample,
    };
    use std::{boxed::Box, vec};

    const MODEL: &[u8] = include_bytes!("../../board/assets/model.tdm");
    type Board = Storage<f32, 158, 45, 3>;

    /// A sensor with `per_tick` samples for every poll round: one that never runs dry.
    struct Flood {
        per_tick: u32,
        left: u32,
    }

    impl Sensor<3> for Flood {
        fn poll(&mut self, now_us: u64) -> Option<Sample<3>> {
            if self.left == 0 {
                self.left = self.per_tick;
                return None;
            }
            self.left -= 1;
            Some(Sample {
                time_us: now_us,
                values: [0.4, 0.1, 0.3],
            })
        }
    }

    type Flooded<'a> = Devices<ManualClock, Flood, RecordingActuator<'a, 6>, ()>;

    /// `run` on the shipped model booted with a sensor of `per_tick` samples a tick.
    fn with_firmware(per_tick: u32, run: impl FnOnce(&mut Firmware<158, 45, 3>, &mut Flooded)) {
        let mut storage = Box::new(Board::new());
        let mut out = vec![0.0f32; 6 * 8];
        let mut devices = Devices {
            clock: ManualClock::new(),
            sensor: Flood {
                per_tick,
                left: per_tick,
            },
            actuator: RecordingActuator::<6>::new(&mut out),
            log: (),
        };
        let mut fw = Firmware::boot(MODEL, &mut storage, Config::default(), &mut devices);
        assert_eq!(fw.fault(), None);
        run(&mut fw, &mut devices);
    }

    #[test]
    fn counters_stop_at_their_largest_value_instead_of_overflowing() {
        // Sample 2³² of a 1 kHz sensor comes after 49.7 days: `received += 1` had panicked
        // (overflow checks on) or wrapped (off), breaking the counters' balance.
        with_firmware(3, |fw, devices| {
            let near = u32::MAX - 1;
            fw.counters = Counters {
                ticks: near,
                commands: near,
                received: near,
                overruns: near,
                stale: near,
                updates: near,
                outliers: near,
                non_finite: near,
                rejected: near,
                missing: near,
                held: near,
                late: near,
                command_errors: near,
                stop_errors: near,
            };
            fw.run(devices, 4);
            let c = fw.counters();
            assert_eq!(
                (c.ticks, c.commands, c.received, c.stale, c.updates),
                (u32::MAX, u32::MAX, u32::MAX, u32::MAX, u32::MAX)
            );
        });
    }

    #[test]
    fn the_schedule_keeps_its_rate_past_two_to_the_32_ticks() {
        // Tick 2³² at 120 Hz is 414 days after boot. The tick count had saturated, so every
        // deadline from then on was the same and the loop ran as fast as the CPU went.
        with_firmware(1, |fw, devices| {
            fw.tick = u64::from(u32::MAX) - 2;
            let mut times = vec![];
            for _ in 0..6 {
                fw.tick(devices);
                times.push(devices.clock.now());
            }
            for w in times.windows(2) {
                let period = w[1] - w[0];
                assert!((8333..=8334).contains(&period), "{times:?}");
            }
            assert_eq!(fw.counters().ticks, 6);
        });
        // Deadlines far beyond any real run do not overflow either (1e13 ticks is 2,600 years
        // at 120 Hz; past u64's range the product stops at its largest value).
        let config = Config::default();
        let far = config.deadline_us(10_000_000_000_000);
        assert_eq!(far, 83_333_333_333_341_666);
        assert_eq!(config.deadline_us(u64::MAX), u64::MAX / 120);
        assert_eq!(config.deadline_us(119), 1_000_000);
        assert_eq!(config.deadline_us(0), 8333);
    }
}
