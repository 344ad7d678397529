//! The seam to the sensor that measures the observed agent.

/// One measurement of the M observed dofs (the observed space's units, e.g. metres), with the
/// time it was received.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Sample<const M: usize> {
    /// When the sample was received, on the loop's [`crate::Clock`] (µs). The loop does not
    /// read it: it steps on the newest sample [`Sensor::poll`] gave since the last tick, however
    /// old, so a sensor that can hand over a stale sample must drop it itself.
    pub time_us: u64,
    /// One value per observed dof, in the model's layout order. A value may be NaN or infinite
    /// (a tracking dropout): the loop counts the sample ([`crate::Counters::non_finite`]) and
    /// predicts without all of it, where `tandem infer` updates on the sample's other values
    /// (an empty CSV cell is a missing value there).
    pub values: [f32; M],
}

/// A source of samples of the observed agent (motion capture, a camera tracker, a force sensor).
///
/// Contract:
/// - [`Sensor::poll`] hands over each received sample exactly once, oldest first, and only
///   samples received at or before `now_us`. It returns `None` when it has nothing new, and must
///   not block: the loop calls it until it returns `None` (at most
///   [`crate::Config::max_polls`] times a tick), so a sensor that buffers a burst delivers the
///   whole burst at the next tick.
/// - Its M is the model's observed dofs; the loop checks that at boot.
pub trait Sensor<const M: usize> {
    /// The next sample received at or before `now_us`, if any.
    fn poll(&mut self, now_us: u64) -> Option<Sample<M>>;
}
