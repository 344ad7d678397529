//! The seam to the robot's joint controllers.

use tandem_core::Estimate;

/// The robot's joints: takes one fused joint command per control tick.
///
/// Contract:
/// - [`Actuator::JOINTS`] is the number of joints driven; the loop refuses at boot a model whose
///   joint space has another number of dofs.
/// - [`Actuator::command`] gets the fused joint-space estimate (eq. 7) of one tick: `mean()` is
///   the position target per joint (radians), `var()` its variance (rad²), [`Actuator::JOINTS`]
///   of each, always finite. It must not block past the tick (queue the command to the drives).
/// - [`Actuator::stop`] brings every joint to a controlled stop and holds it there until the next
///   command. The loop calls it when it has no safe command to send (a model refused at boot, a
///   non-finite estimate, a silent sensor with [`crate::Config::hold_when_silent`]); it may be
///   called more than once.
pub trait Actuator {
    /// Joints driven.
    const JOINTS: usize;
    /// Sends one joint command.
    fn command(&mut self, command: &Estimate<f32>);
    /// Stops and holds every joint.
    fn stop(&mut self);
}
