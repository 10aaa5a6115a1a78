//! The data a diagnosis works on: each trip resampled once to the 10 Hz grid, and the model run
//! over all of them for a given vehicle (in parallel over trips; each trip has its own
//! estimator, the vehicle's parameters are shared).

use crate::estimator::{Estimator, EstimatorConfig, Inputs};
use crate::model::Vehicle;
use crate::replay::STEP_S;
use crate::signals::{Channel, Trace, CHANNEL_COUNT};

/// One trip, resampled.
#[derive(Debug, Clone)]
pub struct Trip {
    /// File name, for messages and the report.
    pub name: String,
    /// Tick times (s).
    pub time_s: Vec<f64>,
    /// Inputs per tick.
    pub inputs: Vec<Inputs>,
    /// Measured fuel rate per tick (g/s); NaN where none.
    pub measured_gps: Vec<f64>,
    /// Which inputs the trip carries at all (any sample).
    pub has: [bool; CHANNEL_COUNT],
}

impl Trip {
    /// Resamples a trace.
    pub fn from_trace(trace: &Trace, stale_after_s: [f64; CHANNEL_COUNT]) -> Trip {
        let mut t = Trip {
            name: trace.origin.clone(),
            time_s: vec![],
            inputs: vec![],
            measured_gps: vec![],
            has: [false; CHANNEL_COUNT],
        };
        for c in Channel::ALL {
            t.has[c.index()] = !trace.series(c).is_empty();
        }
        for tick in trace.ticks(STEP_S, stale_after_s) {
            t.time_s.push(tick.time_s);
            t.measured_gps
                .push(tick.inputs.fuel_gps.unwrap_or(f64::NAN));
            t.inputs.push(tick.inputs);
        }
        t
    }

    /// Does the trip carry this input?
    pub fn carries(&self, c: Channel) -> bool {
        self.has[c.index()]
    }
}

/// Trips with the estimator settings to run them with.
#[derive(Debug, Clone)]
pub struct Dataset {
    pub trips: Vec<Trip>,
    pub config: EstimatorConfig,
}

/// The model's prediction over a dataset: fuel rate per trip per tick (g/s).
pub type Prediction = Vec<Vec<f64>>;

impl Dataset {
    /// Steps with a measurement, in all trips.
    pub fn measured_steps(&self) -> usize {
        self.trips
            .iter()
            .map(|t| t.measured_gps.iter().filter(|m| m.is_finite()).count())
            .sum()
    }

    /// Do all trips carry this input?
    pub fn all_carry(&self, c: Channel) -> bool {
        self.trips.iter().all(|t| t.carries(c))
    }

    /// Runs the model with `vehicle` over every trip.
    pub fn predict(&self, vehicle: &Vehicle) -> Prediction {
        let run = |trip: &Trip| {
            let mut est = Estimator::new(vehicle, self.config);
            trip.inputs
                .iter()
                .map(|x| est.step(x, STEP_S).fuel_predicted_gps)
                .collect::<Vec<f64>>()
        };
        if self.trips.len() < 2 {
            return self.trips.iter().map(run).collect();
        }
        // Two halves on two threads: the machine this runs on has two cores.
        let mid = self.trips.len() / 2;
        std::thread::scope(|s| {
            let h = s.spawn(|| self.trips[mid..].iter().map(run).collect::<Vec<_>>());
            let mut first: Vec<Vec<f64>> = self.trips[..mid].iter().map(run).collect();
            // A panic in the model on the other thread is a bug: pass it on with its message
            // rather than silently dropping that half of the trips.
            match h.join() {
                Ok(rest) => first.extend(rest),
                Err(panic) => std::panic::resume_unwind(panic),
            }
            first
        })
    }

    /// Residuals measured − predicted, flattened over trips, only where measured.
    pub fn residuals(&self, p: &Prediction) -> Vec<f64> {
        let mut r = Vec::with_capacity(self.measured_steps());
        for (trip, pred) in self.trips.iter().zip(p) {
            for (m, q) in trip.measured_gps.iter().zip(pred) {
                if m.is_finite() {
                    r.push(m - q);
                }
            }
        }
        r
    }

    /// A prediction flattened the same way as [`Dataset::residuals`].
    pub fn flatten(&self, p: &Prediction) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.measured_steps());
        for (trip, pred) in self.trips.iter().zip(p) {
            for (m, q) in trip.measured_gps.iter().zip(pred) {
                if m.is_finite() {
                    out.push(*q);
                }
            }
        }
        out
    }

    /// Per-trip boundaries in the flattened vectors: start index of each trip and the end.
    pub fn bounds(&self) -> Vec<usize> {
        let mut b = vec![0];
        for t in &self.trips {
            let n = t.measured_gps.iter().filter(|m| m.is_finite()).count();
            b.push(b.last().unwrap_or(&0) + n);
        }
        b
    }
}
