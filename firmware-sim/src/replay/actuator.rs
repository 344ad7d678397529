//! An actuator that writes the commands down.

use crate::{Actuator, ActuatorError};
use tandem_core::Estimate;

/// An [`Actuator`] of `J` joints that appends each command's means to a borrowed buffer, `J`
/// values a command, and counts what it could not keep and how often it was stopped.
#[derive(Debug)]
pub struct RecordingActuator<'b, const J: usize> {
    out: &'b mut [f32],
    len: usize,
    commands: u32,
    lost: u32,
    stops: u32,
}

impl<'b, const J: usize> RecordingActuator<'b, J> {
    /// Records into `out`; room for `out.len() / J` commands.
    pub fn new(out: &'b mut [f32]) -> Self {
        Self {
            out,
            len: 0,
            commands: 0,
            lost: 0,
            stops: 0,
        }
    }

    /// The recorded means, command after command.
    pub fn recorded(&self) -> &[f32] {
        self.out.get(..self.len).unwrap_or(&[])
    }

    /// Commands received, recorded or not.
    pub fn commands(&self) -> u32 {
        self.commands
    }

    /// Commands that did not fit in the buffer.
    pub fn lost(&self) -> u32 {
        self.lost
    }

    /// Calls of [`Actuator::stop`].
    pub fn stops(&self) -> u32 {
        self.stops
    }
}

impl<const J: usize> Actuator for RecordingActuator<'_, J> {
    const JOINTS: usize = J;

    /// Takes every command; one that does not fit in the buffer is counted lost (a limit of
    /// the record, not of the drives).
    fn command(&mut self, command: &Estimate<f32>) -> Result<(), ActuatorError> {
        self.commands = self.commands.saturating_add(1);
        match self.out.get_mut(self.len..self.len + J) {
            Some(dst) if command.mean().len() == J => {
                dst.copy_from_slice(command.mean());
                self.len += J;
            }
            _ => self.lost = self.lost.saturating_add(1),
        }
        Ok(())
    }

    fn stop(&mut self) -> Result<(), ActuatorError> {
        self.stops = self.stops.saturating_add(1);
        Ok(())
    }
}
