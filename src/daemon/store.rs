//! The latest value of every input from every source, with the time it arrived; the ticker
//! takes a [`Snapshot`] of it each step.
//!
//! Bus readers write [`Sample`]s (already decoded and converted); the snapshot picks, per
//! input, the first source in priority order whose value is younger than the input's staleness
//! limit. An input with no fresh source is missing for the model (which then supplies it) and
//! is reported stale. This is the same priority rule the offline
//! [`TraceBuilder`](crate::signals::can_map::TraceBuilder) applies, so live and replay agree.
//!
//! The daemon's clock is [`Clock`]: monotonic seconds since start, with the Unix time of the
//! start to publish wall-clock times; a step of the system clock (NTP) never makes an input
//! look older or younger than it is.

use std::time::{Instant, SystemTime, UNIX_EPOCH};

use crate::estimator::Inputs;
use crate::signals::can_map::{Sample, MAX_SOURCES};
use crate::signals::{Channel, CHANNEL_COUNT};

/// Monotonic time since the daemon started, and the Unix time of that start.
#[derive(Debug, Clone, Copy)]
pub struct Clock {
    start: Instant,
    unix_start_s: f64,
}

impl Default for Clock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock {
    /// Starts now.
    pub fn new() -> Self {
        let unix_start_s = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64());
        Clock {
            start: Instant::now(),
            unix_start_s,
        }
    }

    /// Seconds since start (monotonic).
    pub fn now_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Unix time (s) of a clock reading.
    pub fn unix_s(&self, t_s: f64) -> f64 {
        self.unix_start_s + t_s
    }
}

/// Latest values per input and source.
#[derive(Debug, Clone)]
pub struct Store {
    latest: [[Option<(f64, f64)>; MAX_SOURCES]; CHANNEL_COUNT],
    stale_after_s: [f64; CHANNEL_COUNT],
    configured: [bool; CHANNEL_COUNT],
    /// Samples taken.
    pub samples: u64,
}

/// What the store held at one instant: value and age per input, and which were stale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Snapshot {
    /// The winning fresh value per input (canonical units), `None` when missing.
    pub values: [Option<f64>; CHANNEL_COUNT],
    /// Age of the value used, or of the freshest source when all are stale (s).
    pub ages_s: [Option<f64>; CHANNEL_COUNT],
    /// Priority of the source used per input.
    pub source: [Option<u8>; CHANNEL_COUNT],
    /// Bit per input (by [`Channel::index`]) that has sources configured but no fresh value.
    pub stale_mask: u16,
}

impl Store {
    /// An empty store; `configured` says which inputs have sources (only those can be stale).
    pub fn new(stale_after_s: [f64; CHANNEL_COUNT], configured: [bool; CHANNEL_COUNT]) -> Self {
        Store {
            latest: [[None; MAX_SOURCES]; CHANNEL_COUNT],
            stale_after_s,
            configured,
            samples: 0,
        }
    }

    /// Takes one sample (the newest wins per source).
    #[inline]
    pub fn put(&mut self, s: Sample) {
        let p = usize::from(s.priority).min(MAX_SOURCES - 1);
        let slot = &mut self.latest[s.channel.index()][p];
        if slot.is_none_or(|(t, _)| s.t_s >= t) {
            *slot = Some((s.t_s, s.value));
        }
        self.samples += 1;
    }

    /// The inputs at time `now_s`.
    pub fn snapshot(&self, now_s: f64) -> Snapshot {
        let mut snap = Snapshot {
            values: [None; CHANNEL_COUNT],
            ages_s: [None; CHANNEL_COUNT],
            source: [None; CHANNEL_COUNT],
            stale_mask: 0,
        };
        for ch in Channel::ALL {
            let i = ch.index();
            let limit = self.stale_after_s[i];
            let mut freshest: Option<f64> = None;
            for (p, slot) in self.latest[i].iter().enumerate() {
                let Some((t, v)) = *slot else { continue };
                let age = (now_s - t).max(0.0);
                if age <= limit {
                    snap.values[i] = Some(v);
                    snap.ages_s[i] = Some(age);
                    snap.source[i] = Some(p as u8);
                    break;
                }
                freshest = Some(freshest.map_or(age, |f: f64| f.min(age)));
            }
            if snap.values[i].is_none() {
                snap.ages_s[i] = freshest;
                if self.configured[i] {
                    snap.stale_mask |= 1 << i;
                }
            }
        }
        snap
    }
}

impl Snapshot {
    /// The estimator's inputs, converted from canonical units as the offline resampler does.
    pub fn inputs(&self) -> Inputs {
        let get = |c: Channel| self.values[c.index()];
        Inputs {
            speed_mps: get(Channel::Speed).unwrap_or(0.0).max(0.0) / 3.6,
            engine_rpm: get(Channel::EngineRpm),
            pedal_pct: get(Channel::Pedal),
            gear: get(Channel::Gear).map(|g| g.round().clamp(0.0, 12.0) as u8),
            engine_torque_nm: get(Channel::EngineTorque),
            coolant_c: get(Channel::Coolant),
            oil_c: get(Channel::Oil),
            trans_oil_c: get(Channel::TransOil),
            catalyst_c: get(Channel::Catalyst),
            ambient_c: get(Channel::Ambient),
            baro_pa: get(Channel::Baro).map(|k| k * 1000.0),
            elevation_m: get(Channel::Elevation),
            grade: get(Channel::Grade).map(|g| g / 100.0),
            ac_on: get(Channel::AcOn).map(|a| a >= 0.5),
            fuel_gps: get(Channel::FuelRate),
        }
    }

    /// Names of the stale inputs.
    pub fn stale_names(&self) -> Vec<&'static str> {
        Channel::ALL
            .iter()
            .filter(|c| self.stale_mask & (1 << c.index()) != 0)
            .map(|c| c.column())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_fresh_source_wins_and_stale_is_reported() {
        let mut stale = [1.0; CHANNEL_COUNT];
        stale[Channel::Coolant.index()] = 2.0;
        let mut configured = [false; CHANNEL_COUNT];
        configured[Channel::Coolant.index()] = true;
        configured[Channel::Speed.index()] = true;
        let mut s = Store::new(stale, configured);
        let put = |s: &mut Store, p: u8, t: f64, v: f64| {
            s.put(Sample {
                channel: Channel::Coolant,
                priority: p,
                t_s: t,
                value: v,
            })
        };
        put(&mut s, 1, 0.0, 40.0); // ECU
        put(&mut s, 0, 0.5, 41.5); // thermocouple
        put(&mut s, 1, 2.0, 42.0);
        let snap = s.snapshot(2.4);
        assert_eq!(snap.values[Channel::Coolant.index()], Some(41.5));
        assert_eq!(snap.source[Channel::Coolant.index()], Some(0));
        let snap = s.snapshot(3.0);
        assert_eq!(snap.values[Channel::Coolant.index()], Some(42.0));
        assert_eq!(snap.source[Channel::Coolant.index()], Some(1));
        let snap = s.snapshot(10.0);
        assert_eq!(snap.values[Channel::Coolant.index()], None);
        assert!((snap.ages_s[Channel::Coolant.index()].unwrap() - 8.0).abs() < 1e-9);
        assert_eq!(snap.stale_names(), vec!["speed_kph", "coolant_c"]);
        assert_eq!(snap.inputs().speed_mps, 0.0);
    }
}
