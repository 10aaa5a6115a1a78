//! Exponential back-off between attempts to reach something that went away: a CAN interface
//! the daemon reopens, the daemon's socket that `watch` reconnects to. Doubling from a short
//! first delay finds a restarting peer again within a second or two, and an absent one costs
//! almost nothing.

use std::time::Duration;

/// Delays doubling from `min` up to `max`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Backoff {
    min: Duration,
    max: Duration,
    next: Duration,
}

impl Backoff {
    /// Starts at `min`, doubles up to `max`.
    pub fn new(min: Duration, max: Duration) -> Self {
        Backoff {
            min,
            max,
            next: min,
        }
    }

    /// The delay to wait now; the next one is twice as long, up to the maximum.
    pub fn next_delay(&mut self) -> Duration {
        let d = self.next;
        self.next = (self.next * 2).min(self.max);
        d
    }

    /// The delay [`Backoff::next_delay`] will give next (for a log line saying when).
    pub fn upcoming(&self) -> Duration {
        self.next
    }

    /// True once the delays have reached the maximum (repeated failures need not all be
    /// logged).
    pub fn at_max(&self) -> bool {
        self.next >= self.max
    }

    /// Back to the shortest delay, after the peer delivered again.
    pub fn reset(&mut self) {
        self.next = self.min;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The daemon's interface delays (100 ms to 5 s) and `watch`'s (250 ms to 1 s here).
    #[test]
    fn doubles_to_the_cap_and_resets() {
        let mut b = Backoff::new(Duration::from_millis(100), Duration::from_secs(5));
        let d: Vec<u128> = (0..8).map(|_| b.next_delay().as_millis()).collect();
        assert_eq!(d, vec![100, 200, 400, 800, 1600, 3200, 5000, 5000]);
        assert!(b.at_max());
        b.reset();
        assert!(!b.at_max());
        assert_eq!(b.upcoming().as_millis(), 100);
        assert_eq!(b.next_delay().as_millis(), 100);

        let mut b = Backoff::new(Duration::from_millis(250), Duration::from_secs(1));
        let ms: Vec<_> = (0..4).map(|_| b.next_delay().as_millis()).collect();
        assert_eq!(ms, [250, 500, 1000, 1000]);
        b.reset();
        assert_eq!(b.next_delay().as_millis(), 250);
    }
}
