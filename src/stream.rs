//! The estimate stream: one record per step with the signal ages, as CSV (`--out`) and as JSON
//! lines (the daemon's socket, `watch`). Column and field names are fixed: other tools read them.

use std::io::Write;

use serde::Serialize;

use crate::estimator::Estimate;
use crate::model::{Effect, EFFECT_COUNT};
use crate::signals::{Channel, CHANNEL_COUNT};

/// One published estimate: the step's time on the source clock, the estimate and the age of
/// each input signal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamRecord {
    pub time_s: f64,
    pub estimate: Estimate,
    pub ages_s: [Option<f64>; CHANNEL_COUNT],
}

/// The JSON form of a record (flat, units in names).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct StreamJson {
    pub time_s: f64,
    pub speed_kph: f64,
    pub fuel_measured_gps: Option<f64>,
    pub fuel_predicted_gps: f64,
    pub residual_gps: Option<f64>,
    pub fuel_measured_g: f64,
    pub fuel_predicted_g: f64,
    /// Predicted fuel over the steps that had a measurement (g): the base of the running error.
    pub fuel_predicted_matched_g: f64,
    pub mpg_measured: Option<f64>,
    pub mpg_predicted: Option<f64>,
    pub coolant_model_c: f64,
    pub coolant_measured_c: Option<f64>,
    pub oil_model_c: f64,
    pub oil_measured_c: Option<f64>,
    pub trans_oil_model_c: f64,
    pub trans_oil_measured_c: Option<f64>,
    pub catalyst_model_c: f64,
    pub catalyst_measured_c: Option<f64>,
    pub gear_model: u8,
    pub gear_measured: Option<u8>,
    pub engine_rpm_model: f64,
    pub engine_rpm_measured: Option<f64>,
    /// Fuel each effect adds now, by effect name (g/s).
    pub effect_fuel_gps: std::collections::BTreeMap<&'static str, f64>,
    pub wind_band_low_gps: f64,
    pub wind_band_high_gps: f64,
    /// Age of each input's latest sample, by input name (s); null if never seen.
    pub age_s: std::collections::BTreeMap<&'static str, Option<f64>>,
}

impl StreamRecord {
    /// The JSON-lines form.
    pub fn to_json(&self) -> StreamJson {
        let e = &self.estimate;
        StreamJson {
            time_s: self.time_s,
            speed_kph: e.speed_mps * 3.6,
            fuel_measured_gps: e.fuel_measured_gps,
            fuel_predicted_gps: e.fuel_predicted_gps,
            residual_gps: e.residual_gps,
            fuel_measured_g: e.fuel_measured_g,
            fuel_predicted_g: e.fuel_predicted_g,
            fuel_predicted_matched_g: e.fuel_predicted_matched_g,
            mpg_measured: e.mpg_measured,
            mpg_predicted: e.mpg_predicted,
            coolant_model_c: e.modelled.coolant_c,
            coolant_measured_c: e.measured_coolant_c,
            oil_model_c: e.modelled.oil_c,
            oil_measured_c: e.measured_oil_c,
            trans_oil_model_c: e.modelled.trans_oil_c,
            trans_oil_measured_c: e.measured_trans_oil_c,
            catalyst_model_c: e.modelled.catalyst_c,
            catalyst_measured_c: e.measured_catalyst_c,
            gear_model: e.gear_modelled,
            gear_measured: e.gear_measured,
            engine_rpm_model: e.engine_rpm_modelled,
            engine_rpm_measured: e.engine_rpm_measured,
            effect_fuel_gps: Effect::ALL
                .iter()
                .map(|x| (x.name(), e.effect_fuel_gps[x.index()]))
                .collect(),
            wind_band_low_gps: e.wind_band_gps.0,
            wind_band_high_gps: e.wind_band_gps.1,
            age_s: Channel::ALL
                .iter()
                .map(|c| (c.short(), self.ages_s[c.index()]))
                .collect(),
        }
    }
}

/// Writes the estimate stream as CSV.
pub struct CsvStream<W: Write> {
    out: W,
}

impl<W: Write> CsvStream<W> {
    /// Writes the header and returns the writer.
    pub fn new(mut out: W) -> std::io::Result<Self> {
        let mut h = String::from(
            "time_s,speed_kph,fuel_measured_gps,fuel_predicted_gps,residual_gps,fuel_measured_g,fuel_predicted_g,mpg_measured,mpg_predicted,\
coolant_model_c,coolant_measured_c,oil_model_c,oil_measured_c,trans_oil_model_c,trans_oil_measured_c,catalyst_model_c,catalyst_measured_c,\
gear_model,gear_measured,engine_rpm_model,engine_rpm_measured",
        );
        for e in Effect::ALL {
            h.push_str(&format!(",effect_{}_gps", e.name()));
        }
        h.push_str(",wind_band_low_gps,wind_band_high_gps");
        for c in Channel::ALL {
            h.push_str(&format!(",age_{}_s", c.short()));
        }
        writeln!(out, "{h}")?;
        Ok(CsvStream { out })
    }

    /// Appends one record.
    pub fn write(&mut self, r: &StreamRecord) -> std::io::Result<()> {
        let e = &r.estimate;
        let o = |x: Option<f64>, prec: usize| x.map_or(String::new(), |v| format!("{v:.prec$}"));
        let w = &mut self.out;
        write!(
            w,
            "{:.2},{:.3},{},{:.5},{},{:.3},{:.3},{},{},{:.2},{},{:.2},{},{:.2},{},{:.1},{},{},{},{:.1},{}",
            r.time_s,
            e.speed_mps * 3.6,
            o(e.fuel_measured_gps, 5),
            e.fuel_predicted_gps,
            o(e.residual_gps, 5),
            e.fuel_measured_g,
            e.fuel_predicted_g,
            o(e.mpg_measured, 3),
            o(e.mpg_predicted, 3),
            e.modelled.coolant_c,
            o(e.measured_coolant_c, 2),
            e.modelled.oil_c,
            o(e.measured_oil_c, 2),
            e.modelled.trans_oil_c,
            o(e.measured_trans_oil_c, 2),
            e.modelled.catalyst_c,
            o(e.measured_catalyst_c, 1),
            e.gear_modelled,
            e.gear_measured.map_or(String::new(), |g| g.to_string()),
            e.engine_rpm_modelled,
            o(e.engine_rpm_measured, 1),
        )?;
        for i in 0..EFFECT_COUNT {
            write!(w, ",{:.5}", e.effect_fuel_gps[i])?;
        }
        write!(w, ",{:.5},{:.5}", e.wind_band_gps.0, e.wind_band_gps.1)?;
        for a in &r.ages_s {
            write!(w, ",{}", o(*a, 2))?;
        }
        writeln!(w)
    }

    /// The writer underneath (to sync it).
    pub fn get_mut(&mut self) -> &mut W {
        &mut self.out
    }

    /// Flushes and returns the writer.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}
