//! The stuck rule, one place for the daemon's store and the offline trace builder so that live
//! and replay agree: a non-zero value of one source that has not changed to the bit for longer
//! than its input's limit while the vehicle moves is stuck (a frozen gateway or sensor). Live
//! sensors move by at least one DBC step now and then; a frozen one repeats the same bits. At
//! a standstill an idle governor may hold engine speed, torque and fuel rate exactly, so the
//! stuck clock only runs while moving.

use crate::signals::sample::{Sample, MAX_SOURCES};
use crate::signals::{Channel, CHANNEL_COUNT};

/// Below this vehicle speed (km/h) the vehicle stands still.
pub const STANDSTILL_KPH: f64 = 0.5;

/// When each source's value last changed, and when the vehicle last stood still.
#[derive(Debug, Clone)]
pub struct StuckClock {
    limit_s: [f64; CHANNEL_COUNT],
    last_v: [[f64; MAX_SOURCES]; CHANNEL_COUNT],
    changed_at: [[f64; MAX_SOURCES]; CHANNEL_COUNT],
    last_standstill_s: f64,
}

impl StuckClock {
    /// A clock with the stuck limit per input (s; 0: not checked).
    pub fn new(limit_s: [f64; CHANNEL_COUNT]) -> Self {
        StuckClock {
            limit_s,
            last_v: [[f64::NAN; MAX_SOURCES]; CHANNEL_COUNT],
            changed_at: [[f64::NEG_INFINITY; MAX_SOURCES]; CHANNEL_COUNT],
            last_standstill_s: f64::NEG_INFINITY,
        }
    }

    /// Notes a vehicle-speed sample at or near zero (any other sample is ignored).
    #[inline]
    pub fn note_standstill(&mut self, s: &Sample) {
        if s.channel == Channel::Speed && s.value.abs() < STANDSTILL_KPH {
            self.last_standstill_s = self.last_standstill_s.max(s.t_s);
        }
    }

    /// Notes the value a source now holds (the newest sample of that source).
    #[inline]
    pub fn note_value(&mut self, s: &Sample) {
        let (c, p) = (
            s.channel.index(),
            usize::from(s.priority).min(MAX_SOURCES - 1),
        );
        if self.last_v[c][p].to_bits() != s.value.to_bits() {
            self.last_v[c][p] = s.value;
            self.changed_at[c][p] = s.t_s;
        }
    }

    /// Whether source `p` of input `c`, holding `value`, is stuck at time `now_s`.
    #[inline]
    pub fn is_stuck(&self, c: Channel, p: usize, value: f64, now_s: f64) -> bool {
        let (i, p) = (c.index(), p.min(MAX_SOURCES - 1));
        let limit = self.limit_s[i];
        limit > 0.0
            && value != 0.0
            && now_s - self.changed_at[i][p].max(self.last_standstill_s) > limit
    }

    /// Whether input `c` is checked at all.
    pub fn checks(&self, c: Channel) -> bool {
        self.limit_s[c.index()] > 0.0
    }
}
