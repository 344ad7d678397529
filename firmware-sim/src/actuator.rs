//! The seam to the robot's joint controllers.

use tandem_core::Estimate;

/// The robot's joints: takes one fused joint command per control tick.
///
/// Contract:
/// - [`Actuator::JOINTS`] is the number of joints driven; the loop refuses at boot a model whose
///   joint space has another number of dofs.
/// - [`Actuator::command`] gets the fused joint-space estimate (eq. 7) of one tick: `mean()` is
///   the position target per joint, `var()` its variance, in the units of the training demos'
///   joint columns (radians and rad² for the shipped datasets), [`Actuator::JOINTS`] of each,
///   always finite but not bounded: a model trained without `[filter] gate` takes a tracker
///   glitch in full (crate docs, Embedding), so clamp to the joints' range here. It must not
///   block past the tick (queue the command to the drives). It returns an [`ActuatorError`]
///   when the drives did not take the command (a bus error, a drive in fault): the loop counts
///   it ([`crate::Counters::command_errors`]), reports the first of each stretch
///   ([`crate::Event::CommandFailed`]), stops the robot after
///   [`crate::Config::stop_after_refused_commands`] in a row, and commands again the next tick.
/// - [`Actuator::stop`] brings every joint to a controlled stop and holds it there until the next
///   command. The loop calls it when it has no safe command to send (a model refused at boot, a
///   non-finite estimate, a silent sensor with [`crate::Config::hold_when_silent`], refused
///   commands); it may be called more than once. It returns an [`ActuatorError`] when the
///   drives did not take the stop: the loop counts it ([`crate::Counters::stop_errors`]),
///   reports the first of each stretch ([`crate::Event::StopFailed`]), and asks for the stop
///   again every tick that sends no command, until the drives take it (or take a command).
pub trait Actuator {
    /// Joints driven.
    const JOINTS: usize;
    /// Sends one joint command.
    ///
    /// # Errors
    /// An [`ActuatorError`] with a code of the driver's own when the drives did not take it.
    fn command(&mut self, command: &Estimate<f32>) -> Result<(), ActuatorError>;
    /// Stops and holds every joint.
    ///
    /// # Errors
    /// An [`ActuatorError`] with a code of the driver's own when the drives did not take it.
    fn stop(&mut self) -> Result<(), ActuatorError>;
}

/// Why the drives did not take a command: a code of the actuator driver's own (a bus error, a
/// drive's fault register), reported as is in [`crate::Event::CommandFailed`] and
/// [`crate::Event::StopFailed`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ActuatorError(pub u16);
