//! Where model and measurement disagree: stretches of large, persistent residual, each with its
//! time span, size and what was going on (climbing, A/C on, minutes after a cold start, speed
//! band, ambient).

use serde::Serialize;

use crate::diagnose::dataset::Dataset;
use crate::diagnose::stats::moving_average;

/// Window of the moving average that finds persistent residual (steps of 0.1 s): 30 s.
pub const WINDOW_STEPS: usize = 300;
/// Shortest stretch reported (s).
pub const MIN_STRETCH_S: f64 = 20.0;

/// One stretch of persistent residual.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Stretch {
    pub trip: String,
    pub start_s: f64,
    pub end_s: f64,
    /// Mean residual over the stretch, measured − predicted (g/s).
    pub mean_residual_gps: f64,
    /// Fuel the model misses over the stretch (g).
    pub missing_g: f64,
    /// What was going on, in words.
    pub context: String,
}

/// Finds the stretches where the 30-s mean residual exceeds `threshold_gps` for at least 20 s,
/// largest missing fuel first, at most `max` of them.
pub fn find(data: &Dataset, residual: &[f64], threshold_gps: f64, max: usize) -> Vec<Stretch> {
    let bounds = data.bounds();
    let ma = moving_average(residual, &bounds, WINDOW_STEPS);
    let mut out = Vec::new();
    for (t, trip) in data.trips.iter().enumerate() {
        // Indices of measured steps in this trip, to map flattened positions to ticks.
        let ticks: Vec<usize> = (0..trip.measured_gps.len())
            .filter(|&i| trip.measured_gps[i].is_finite())
            .collect();
        let (a, b) = (bounds[t], bounds[t + 1]);
        let mut i = a;
        while i < b {
            let sign = ma[i].signum();
            if ma[i].abs() <= threshold_gps {
                i += 1;
                continue;
            }
            let start = i;
            while i < b && ma[i].abs() > threshold_gps && ma[i].signum() == sign {
                i += 1;
            }
            let (t0, t1) = (trip.time_s[ticks[start - a]], trip.time_s[ticks[i - 1 - a]]);
            if t1 - t0 < MIN_STRETCH_S {
                continue;
            }
            let seg = &residual[start..i];
            let mean = seg.iter().sum::<f64>() / seg.len() as f64;
            out.push(Stretch {
                trip: trip.name.clone(),
                start_s: t0,
                end_s: t1,
                mean_residual_gps: mean,
                missing_g: mean * seg.len() as f64 * 0.1,
                context: describe(trip, &ticks[start - a..i - a]),
            });
        }
    }
    out.sort_by(|x, y| y.missing_g.abs().total_cmp(&x.missing_g.abs()));
    out.truncate(max);
    out
}

/// Words for what was going on over the given ticks of a trip.
fn describe(trip: &crate::diagnose::dataset::Trip, ticks: &[usize]) -> String {
    let n = ticks.len().max(1) as f64;
    let mean = |f: &dyn Fn(usize) -> Option<f64>| {
        let vals: Vec<f64> = ticks.iter().filter_map(|&i| f(i)).collect();
        (!vals.is_empty()).then(|| vals.iter().sum::<f64>() / vals.len() as f64)
    };
    let mut words = Vec::new();
    let speed_kph = mean(&|i| Some(trip.inputs[i].speed_mps * 3.6)).unwrap_or(0.0);
    words.push(match speed_kph {
        s if s < 5.0 => "standing".to_string(),
        s if s < 50.0 => format!("city speeds (mean {s:.0} km/h)"),
        s if s < 90.0 => format!("suburban speeds (mean {s:.0} km/h)"),
        s => format!("high speed (mean {s:.0} km/h)"),
    });
    let grade = mean(&|i| trip.inputs[i].grade).or_else(|| {
        // Elevation over distance where there is no grade signal.
        let (a, b) = (*ticks.first()?, *ticks.last()?);
        let dh = trip.inputs[b].elevation_m? - trip.inputs[a].elevation_m?;
        let dist: f64 = ticks.iter().map(|&i| trip.inputs[i].speed_mps * 0.1).sum();
        (dist > 50.0).then(|| dh / dist)
    });
    if let Some(g) = grade {
        if g > 0.01 {
            words.push(format!("climbing ({:.1} %)", 100.0 * g));
        } else if g < -0.01 {
            words.push(format!("descending ({:.1} %)", 100.0 * g));
        }
    }
    let ac = ticks
        .iter()
        .filter(|&&i| trip.inputs[i].ac_on == Some(true))
        .count() as f64
        / n;
    if ac > 0.5 {
        words.push(format!("A/C on ({:.0} % of the time)", 100.0 * ac));
    }
    let t0 = trip.time_s.first().copied().unwrap_or(0.0);
    let minutes = (trip.time_s[ticks[0]] - t0) / 60.0;
    let coolant = mean(&|i| trip.inputs[i].coolant_c);
    match coolant {
        Some(c) if c < 60.0 => words.push(format!(
            "{minutes:.0} min after start, coolant {c:.0} °C (cold)"
        )),
        None if minutes < 10.0 => words.push(format!("{minutes:.0} min after start")),
        _ => {}
    }
    if let Some(a) = mean(&|i| trip.inputs[i].ambient_c) {
        words.push(format!("ambient {a:.0} °C"));
    }
    words.join(", ")
}
