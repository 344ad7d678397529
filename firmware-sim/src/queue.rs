//! The bounded queue between the sensor and the loop.

use crate::Sample;
use heapless::Deque;

/// Up to `Q` samples waiting for the next tick. It never grows: when full, the oldest sample
/// makes room for the newest (the newest is what the next tick uses) and the loss is counted.
///
/// The firmware owns its queue and fills it from [`crate::Sensor::poll`] at the start of each
/// tick. A sensor driver that receives in an interrupt keeps its own interrupt-safe queue
/// (a `heapless::spsc` one, say) and hands its frames over in `poll`, as the crate docs'
/// *Your own hardware* sketch does.
#[derive(Debug)]
pub struct SampleQueue<const M: usize, const Q: usize> {
    samples: Deque<Sample<M>, Q>,
    overruns: u32,
}

impl<const M: usize, const Q: usize> SampleQueue<M, Q> {
    const HAS_ROOM: () = assert!(Q >= 1, "the sample queue needs room for one sample");

    /// An empty queue.
    pub const fn new() -> Self {
        let () = Self::HAS_ROOM;
        Self {
            samples: Deque::new(),
            overruns: 0,
        }
    }

    /// Queues a sample.
    ///
    /// # Errors
    /// When the queue was full: the oldest sample, dropped to make room (an overrun, counted).
    pub fn push(&mut self, sample: Sample<M>) -> Result<(), Sample<M>> {
        match self.samples.push_back(sample) {
            Ok(()) => Ok(()),
            Err(sample) => {
                self.overruns = self.overruns.saturating_add(1);
                let oldest = self.samples.pop_front();
                // Cannot fail: one slot was just freed.
                let _ = self.samples.push_back(sample);
                Err(oldest.unwrap_or(sample))
            }
        }
    }

    /// Empties the queue, returning the newest sample and how many older ones it superseded.
    pub fn take_latest(&mut self) -> (Option<Sample<M>>, usize) {
        let latest = self.samples.pop_back();
        let stale = self.samples.len();
        self.samples.clear();
        (latest, stale)
    }

    /// Samples waiting.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether no sample is waiting.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Samples dropped because the queue was full, since it was made.
    pub fn overruns(&self) -> u32 {
        self.overruns
    }
}

impl<const M: usize, const Q: usize> Default for SampleQueue<M, Q> {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: u64) -> Sample<1> {
        Sample {
            time_us: t,
            values: [t as f32],
        }
    }

    #[test]
    fn a_full_queue_drops_the_oldest_and_counts_it() {
        let mut q: SampleQueue<1, 2> = SampleQueue::new();
        assert_eq!(q.push(sample(1)), Ok(()));
        assert_eq!(q.push(sample(2)), Ok(()));
        assert_eq!(q.push(sample(3)), Err(sample(1)));
        assert_eq!((q.len(), q.overruns()), (2, 1));
        assert_eq!(q.take_latest(), (Some(sample(3)), 1));
        assert!(q.is_empty());
        assert_eq!(q.take_latest(), (None, 0));
    }
}
