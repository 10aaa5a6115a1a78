//! One trip's row of the per-trip summary table: the replay summary (distance, fuel both ways,
//! error, RMSE, economy), the fuel each effect added, the conditions the trip ran in, and the
//! run's settings, so that a table of a fleet's trips says on each row what made it. The same
//! rows are the `files` list of `--summary-json`, the lines of `--summary-csv` and the rows of
//! `--summary-parquet`; their columns come from [`TripRow`]'s serde form
//! ([`crate::columnar`]).

use std::io::Write;

use serde::ser::SerializeMap;
use serde::{Serialize, Serializer};

use crate::columnar::table::TableError;
use crate::columnar::{flatten_named, Cell, ParquetTable, Schema};
use crate::model::{Effect, EFFECT_COUNT};
use crate::stream::StreamRecord;
use crate::summary::Summary;

/// Fuel each effect added over the trip (g), by [`Effect::index`]; a map by effect name, so
/// the table's columns are `effect_NAME_g`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EffectTotals(pub [f64; EFFECT_COUNT]);

impl Serialize for EffectTotals {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(EFFECT_COUNT))?;
        for e in Effect::ALL {
            m.serialize_entry(e.name(), &self.0[e.index()])?;
        }
        m.end()
    }
}

/// The run's settings, the same on every row of one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSettings {
    /// `observer` or `simulation`.
    pub mode: String,
    /// Ambient temperature where none is measured (°C).
    pub default_ambient_c: f64,
    /// Start temperature where nothing is measured (°C); absent: from the vehicle file.
    pub start_c: Option<f64>,
    /// The effects switched on, comma-separated.
    pub effects_on: String,
    /// Every effect switched off (`--baseline`).
    pub baseline: bool,
    /// The fueltwin version that made the row.
    pub fueltwin_version: String,
}

/// One trip's row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TripRow {
    /// The replay summary, `file` first among its fields.
    #[serde(flatten)]
    pub summary: Summary,
    /// Fuel each effect added (g): Σ effect_fuel_gps · Δt.
    pub effect_fuel_g: EffectTotals,
    /// Ambient temperature the estimator used (°C): mean, lowest, highest over the steps.
    pub ambient_mean_c: Option<f64>,
    pub ambient_min_c: Option<f64>,
    pub ambient_max_c: Option<f64>,
    /// Mean air density the estimator used (kg/m³): altitude and temperature together.
    pub air_density_mean_kg_m3: Option<f64>,
    /// Modelled coolant temperature at the first step (°C): a cold or a hot start.
    pub start_coolant_c: Option<f64>,
    /// Measured coolant temperature at the first step that had one (°C).
    pub start_coolant_measured_c: Option<f64>,
    /// Height climbed (m): Σ max(grade, 0) · v · Δt.
    pub climb_m: f64,
    /// Share of the steps with the A/C compressor loaded (%).
    pub ac_on_pct: Option<f64>,
    /// Mean speed over the trip's steps (km/h).
    pub mean_speed_kph: Option<f64>,
    /// The run's settings.
    #[serde(flatten)]
    pub settings: RunSettings,
}

/// The sums a [`TripRow`] is made of, fed one record per step.
#[derive(Debug, Clone)]
pub struct TripStats {
    steps: u64,
    effect_g: [f64; EFFECT_COUNT],
    ambient_sum_c: f64,
    /// Lowest and highest ambient so far (°C), NaN before the first step: `f64::min` and
    /// `f64::max` return the other operand of a NaN, so the first step's ambient replaces it
    /// and the running bound needs no `Option` (a tag test and store a step each).
    ambient_min_c: f64,
    ambient_max_c: f64,
    density_sum: f64,
    start_coolant_c: Option<f64>,
    start_coolant_measured_c: Option<f64>,
    climb_m: f64,
    ac_steps: u64,
    speed_sum_mps: f64,
}

impl Default for TripStats {
    /// No step yet.
    fn default() -> Self {
        TripStats {
            steps: 0,
            effect_g: [0.0; EFFECT_COUNT],
            ambient_sum_c: 0.0,
            ambient_min_c: f64::NAN,
            ambient_max_c: f64::NAN,
            density_sum: 0.0,
            start_coolant_c: None,
            start_coolant_measured_c: None,
            climb_m: 0.0,
            ac_steps: 0,
            speed_sum_mps: 0.0,
        }
    }
}

impl TripStats {
    /// Adds one step of `dt_s`. Inlined: the replay loop calls it every step.
    #[inline]
    pub fn record(&mut self, r: &StreamRecord, dt_s: f64) {
        let e = &r.estimate;
        self.steps += 1;
        for (sum, g) in self.effect_g.iter_mut().zip(e.effect_fuel_gps) {
            *sum += g * dt_s;
        }
        self.ambient_sum_c += e.ambient_c;
        self.ambient_min_c = self.ambient_min_c.min(e.ambient_c);
        self.ambient_max_c = self.ambient_max_c.max(e.ambient_c);
        self.density_sum += e.air_density_kg_m3;
        self.start_coolant_c.get_or_insert(e.modelled.coolant_c);
        if self.start_coolant_measured_c.is_none() {
            self.start_coolant_measured_c = e.measured_coolant_c;
        }
        self.climb_m += e.grade.max(0.0) * e.speed_mps * dt_s;
        self.ac_steps += u64::from(e.ac_w > 0.0);
        self.speed_sum_mps += e.speed_mps;
    }

    /// The row of a trip with `summary` under `settings`.
    pub fn row(&self, summary: Summary, settings: &RunSettings) -> TripRow {
        let n = self.steps as f64;
        let mean = |sum: f64| (self.steps > 0).then(|| sum / n);
        TripRow {
            summary,
            effect_fuel_g: EffectTotals(self.effect_g),
            ambient_mean_c: mean(self.ambient_sum_c),
            ambient_min_c: (self.steps > 0).then_some(self.ambient_min_c),
            ambient_max_c: (self.steps > 0).then_some(self.ambient_max_c),
            air_density_mean_kg_m3: mean(self.density_sum),
            start_coolant_c: self.start_coolant_c,
            start_coolant_measured_c: self.start_coolant_measured_c,
            climb_m: self.climb_m,
            ac_on_pct: mean(100.0 * self.ac_steps as f64),
            mean_speed_kph: mean(self.speed_sum_mps * 3.6),
            settings: settings.clone(),
        }
    }
}

/// The rows' column names and cells (no row: no columns).
fn table(rows: &[TripRow]) -> Result<(Vec<String>, Vec<Vec<Cell>>), TableError> {
    let mut names = Vec::new();
    let mut cells = Vec::with_capacity(rows.len());
    for r in rows {
        let (n, c) = flatten_named(r)?;
        names = n;
        cells.push(c);
    }
    Ok((names, cells))
}

/// Writes the rows as CSV: a header of the column names, one line per trip, numbers in full
/// (shortest round-trip form), empty cells where there is no value.
pub fn write_csv<W: Write>(rows: &[TripRow], out: W) -> std::io::Result<W> {
    let (names, cells) = table(rows)?;
    let mut w = csv::Writer::from_writer(out);
    w.write_record(&names)?;
    for row in &cells {
        w.write_record(row.iter().map(Cell::csv_text))?;
    }
    w.into_inner().map_err(|e| e.into_error())
}

/// Writes the rows as a Parquet file (types from the cells: text Utf8, counts UInt64, numbers
/// Float64).
pub fn write_parquet<W: Write + Send>(rows: &[TripRow], out: W) -> Result<W, TableError> {
    let (names, cells) = table(rows)?;
    let schema = Schema::infer(names, &cells);
    let mut t = ParquetTable::new(out, schema)?;
    for row in &cells {
        t.push(row)?;
    }
    t.finish()
}

#[cfg(test)]
mod stats_tests {
    use super::*;
    use crate::estimator::{Estimator, EstimatorConfig, Inputs};
    use crate::signals::channel::CHANNEL_COUNT;

    /// The ambient bounds are the lowest and highest ambient of the steps, whichever step has
    /// them (the first included), and absent before any step: what the `Option` form gave.
    #[test]
    fn ambient_bounds_are_the_steps_lowest_and_highest() {
        assert_eq!(
            TripStats::default()
                .row(Summary::default(), &RunSettings::default_for_test())
                .ambient_min_c,
            None
        );
        let v = crate::model::Vehicle::from_toml(
            include_str!("../../config/vehicles/ford-fusion-2011.toml"),
            "fusion",
        )
        .unwrap();
        for ambients in [[10.0, 5.0, 12.0], [3.0, 8.0, 4.0], [-7.0, -7.0, -9.5]] {
            let mut est = Estimator::new(&v, EstimatorConfig::default());
            let mut stats = TripStats::default();
            for (i, a) in ambients.iter().enumerate() {
                let x = Inputs {
                    speed_mps: 10.0,
                    ambient_c: Some(*a),
                    ..Inputs::default()
                };
                let r = StreamRecord {
                    time_s: i as f64 * 0.1,
                    unix_time_s: None,
                    estimate: est.step(&x, 0.1),
                    ages_s: [None; CHANNEL_COUNT],
                };
                stats.record(&r, 0.1);
            }
            let row = stats.row(Summary::default(), &RunSettings::default_for_test());
            let lo = ambients.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = ambients.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            assert_eq!((row.ambient_min_c, row.ambient_max_c), (Some(lo), Some(hi)));
        }
    }

    impl RunSettings {
        /// Settings for a test row.
        fn default_for_test() -> Self {
            RunSettings {
                mode: "observer".into(),
                default_ambient_c: 20.0,
                start_c: None,
                effects_on: String::new(),
                baseline: false,
                fueltwin_version: "0".into(),
            }
        }
    }
}

#[cfg(all(test, feature = "parquet"))]
mod tests {
    use super::*;

    fn settings() -> RunSettings {
        RunSettings {
            mode: "observer".into(),
            default_ambient_c: 22.0,
            start_c: None,
            effects_on: "grade,ac".into(),
            baseline: false,
            fueltwin_version: "0".into(),
        }
    }

    #[test]
    fn the_csv_has_a_column_per_field_and_effect() {
        let mut s = Summary::default();
        s.file = "a,b.csv".into();
        s.distance_km = 1.5;
        let row = TripStats::default().row(s, &settings());
        let text = String::from_utf8(write_csv(&[row.clone(), row], Vec::new()).unwrap()).unwrap();
        let header = text.lines().next().unwrap();
        assert!(
            header.starts_with("distance_km,duration_s,steps,"),
            "{header}"
        );
        for e in Effect::ALL {
            assert!(
                header.contains(&format!("effect_{}_g,", e.name())),
                "{header}"
            );
        }
        assert!(header.ends_with("baseline,fueltwin_version"), "{header}");
        let line = text.lines().nth(1).unwrap();
        assert!(
            line.starts_with("1.5,0,0,") && line.contains(",\"a,b.csv\","),
            "{line}"
        );
        assert_eq!(text.lines().count(), 3);
    }
}
