//! The log seam: what the loop reports besides its counters.

use crate::Error;

/// Something the control loop reports. Ticks are counted from 0 after boot.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Event {
    /// The model was decoded and the filter started.
    Booted {
        /// State length N.
        n: u16,
        /// Ensemble size E.
        e: u16,
        /// Observed dofs M.
        m: u16,
    },
    /// The model was refused at boot: the loop runs on in the safe state, without commands.
    Fault(Error),
    /// The sample queue was full: the oldest sample was dropped to make room.
    Overrun {
        /// Tick during which it happened.
        tick: u32,
    },
    /// A sample held a NaN or an infinity: the tick predicted without it. The first of a
    /// stretch of them, which a finite sample ends (each is counted in
    /// [`crate::Counters::non_finite`]).
    NonFinite {
        /// Tick that took the sample.
        tick: u32,
        /// First non-finite observed dof.
        dof: u8,
    },
    /// The filter skipped its update (S not positive definite, ensemble collapsed, overflow):
    /// the tick predicted only.
    Rejected {
        /// Tick that took the sample.
        tick: u32,
        /// What the filter reported.
        error: tandem_core::Error,
    },
    /// The estimate was not finite: no command was sent and the actuator was asked to stop.
    Held {
        /// Tick concerned.
        tick: u32,
    },
    /// The tick started after the next one was due (the loop is behind its rate).
    Late {
        /// Tick concerned.
        tick: u32,
    },
    /// The actuator did not take a command ([`crate::Actuator::command`] returned an error): the
    /// first refusal of a stretch of them (each is counted in
    /// [`crate::Counters::command_errors`]).
    CommandFailed {
        /// Tick concerned.
        tick: u32,
        /// The actuator's code ([`crate::ActuatorError`]).
        code: u16,
    },
    /// [`crate::Config::stop_after_refused_commands`] commands in a row were refused, so the
    /// robot was asked to stop ([`crate::Actuator::stop`]; a refused stop is then
    /// [`Event::StopFailed`]). The loop commands again the next tick.
    StoppedAfterRefusals {
        /// Tick of the refusal that stopped it.
        tick: u32,
        /// Refusals in a row.
        refused: u16,
    },
    /// The actuator did not take a stop ([`crate::Actuator::stop`] returned an error): the
    /// first of a stretch of them (each counted in [`crate::Counters::stop_errors`]). The loop
    /// asks for the stop again every tick that sends no command, until the drives take it or
    /// take a command; a robot whose drives cannot stop needs a stop outside this loop (a
    /// hardware emergency stop or a watchdog on this event).
    StopFailed {
        /// Tick concerned: 0 for the stop at boot of a refused model (reported before its
        /// [`Event::Fault`]; tick 0 then asks for the stop again).
        tick: u32,
        /// The actuator's code ([`crate::ActuatorError`]).
        code: u16,
    },
    /// The sensor gave no usable sample for [`crate::Config::silence_ticks`] tick periods:
    /// once per such stretch. The filter predicts on; with [`crate::Config::hold_when_silent`]
    /// the actuator was asked to stop too, until a usable sample comes again.
    SensorSilent {
        /// Tick that completed the stretch.
        tick: u32,
        /// Ticks without a usable sample in the stretch so far.
        ticks: u32,
    },
}

/// Where the loop's events go: a UART, an RTT channel, a status frame on a field bus.
///
/// Contract: [`LogSink::event`] is called from the control loop, so it must return quickly and
/// never block; a sink that cannot keep up drops events (the loop's [`crate::Counters`] count
/// everything anyway). `()` is a sink that discards every event.
pub trait LogSink {
    /// Reports one event.
    fn event(&mut self, event: &Event);
}

impl LogSink for () {
    fn event(&mut self, _event: &Event) {}
}

/// A sink that formats events through the crate's logging back end: `defmt` with the `defmt`
/// feature, `log` with the `log` feature, nothing with neither.
#[derive(Clone, Copy, Debug, Default)]
pub struct FmtLog;

impl LogSink for FmtLog {
    fn event(&mut self, event: &Event) {
        match event {
            Event::Booted { .. } => info!("tandem: {:?}", event),
            Event::Fault(_) => error!("tandem: {:?}, safe state: no commands", event),
            Event::StopFailed { .. } => error!("tandem: {:?}, the robot may not be stopped", event),
            Event::StoppedAfterRefusals { .. } => error!("tandem: {:?}, stop asked", event),
            _ => warn!("tandem: {:?}", event),
        }
    }
}
