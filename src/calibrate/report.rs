//! The calibration report: the JSON other tools read and the text on the terminal.
//!
//! Fixed JSON names (the design brief's): `params` {name: value}, `tests` (objects with `file`
//! and `fuel_error_pct`), `rms_fuel_error_pct`. Everything else is extra: status and reasons,
//! uncertainties, bounds, the correlation matrix, errors before calibration, leave-one-out
//! results, data findings and optimiser figures.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::calibrate::checks::{Finding, TestFigures};
use crate::calibrate::{rms, Fit, LooFold};

/// One test in the report.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TestReport {
    pub file: String,
    /// Calibrated fuel error (%).
    pub fuel_error_pct: f64,
    /// Fuel error with the start vehicle (%).
    pub fuel_error_before_pct: f64,
    pub fuel_measured_g: f64,
    pub fuel_predicted_g: f64,
    /// 1 Hz fuel-rate RMSE after and before (g/s).
    pub rate_rmse_gps: f64,
    pub rate_rmse_before_gps: f64,
    /// What the data checks measured.
    pub checks: TestFigures,
}

/// One leave-one-out fold in the report.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FoldReport {
    /// The test left out.
    pub file: String,
    /// Its fuel error predicted by the fit on the other tests (%).
    pub fuel_error_pct: f64,
    pub rate_rmse_gps: f64,
    /// The fold's parameters.
    pub params: BTreeMap<String, f64>,
    /// Why the fold's own fit would be refused (it is reported anyway).
    pub refusals: Vec<String>,
}

/// Leave-one-out in the report.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct LooReport {
    pub tests: Vec<FoldReport>,
    /// RMS of the out-of-sample fuel errors (%).
    pub rms_fuel_error_pct: f64,
    /// Largest out-of-sample |fuel error| (%).
    pub worst_fuel_error_pct: f64,
}

/// The correlation matrix with its labels.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Correlation {
    pub names: Vec<String>,
    pub matrix: Vec<Vec<f64>>,
}

/// The whole report.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Report {
    /// `accepted`, `refused` or `bad_data`.
    pub status: String,
    /// Why refused (or which data are bad).
    pub reasons: Vec<String>,
    pub warnings: Vec<String>,
    /// Vehicle name and where it came from.
    pub vehicle: String,
    pub vehicle_source: String,
    /// Date of the fit (UTC, from the system clock).
    pub date: String,
    /// Fitted values.
    pub params: BTreeMap<String, f64>,
    /// Start values, standard uncertainties and physical bounds.
    pub initial: BTreeMap<String, f64>,
    pub uncertainty: BTreeMap<String, f64>,
    pub bounds: BTreeMap<String, [f64; 2]>,
    pub correlation: Correlation,
    pub tests: Vec<TestReport>,
    /// RMS over tests of the calibrated and of the start vehicle's fuel errors (%).
    pub rms_fuel_error_pct: f64,
    pub rms_fuel_error_before_pct: f64,
    /// Largest calibrated |fuel error| (%).
    pub worst_fuel_error_pct: f64,
    pub leave_one_out: Option<LooReport>,
    /// Data findings (errors stop the fit, warnings do not).
    pub findings: Vec<Finding>,
    /// Weights of the 1 Hz rate residuals and of the cumulative-fuel residual.
    pub weights: [f64; 2],
    pub iterations: usize,
    pub evaluations: usize,
    pub stop_reason: String,
    /// Lag-one autocorrelation of the 1 Hz rate residuals.
    pub autocorrelation: f64,
    /// How the uncertainties were computed.
    pub covariance: String,
    /// Parameters not fitted by default and why.
    pub not_fitted: BTreeMap<String, String>,
}

/// How the uncertainties are computed, for the report.
pub fn covariance_note() -> String {
    format!(
        "sandwich (JᵀJ)⁻¹·S·(JᵀJ)⁻¹, S by Newey–West over {} s of the 1 Hz errors; one standard uncertainty of what the data determine, not of the model's own error (see leave-one-out)",
        crate::calibrate::objective::HAC_LAG_BINS as f64 * crate::calibrate::objective::BIN_S
    )
}

/// What the report says about parameters left out of the defaults.
pub fn not_fitted_notes() -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert(
        "thermal.*_capacitance_j_per_k".into(),
        "not identifiable on hot-start tests without measured temperatures: the nodes stay near their hot temperatures; fit them on cold-start tests in simulation mode".into(),
    );
    m.insert(
        "road_load_scale".into(),
        "not fitted by default: on the three D3 cycles it is identified (about ±2 %) but trades against the engine efficiency and worsens leave-one-out; name it in --params where no coast-down coefficients are known".into(),
    );
    m.insert(
        "body.rolling_resistance, body.drag_coefficient".into(),
        "apart they trade against each other and against the engine efficiency on a handful of cycles; fit them together as road_load_scale".into(),
    );
    m.insert(
        "accessories.alternator_w".into(),
        "a constant load: on the D3 tests it trades against the friction scale (correlation -0.94) and drives it to its bound; the idle speed stands for idle fuel instead".into(),
    );
    m
}

impl Report {
    /// The report of `fit`, with leave-one-out folds if any.
    pub fn new(
        fit: &Fit,
        loo: Option<&[LooFold]>,
        findings: &[Finding],
        figures: &[TestFigures],
        vehicle_source: &str,
        weights: [f64; 2],
    ) -> Report {
        let names: Vec<String> = fit.params.iter().map(|p| p.name.clone()).collect();
        let map = |f: &dyn Fn(&crate::calibrate::ParamResult) -> f64| {
            fit.params
                .iter()
                .map(|p| (p.name.clone(), f(p)))
                .collect::<BTreeMap<_, _>>()
        };
        let tests = fit
            .after
            .iter()
            .zip(&fit.before)
            .enumerate()
            .map(|(i, (a, b))| TestReport {
                file: a.file.clone(),
                fuel_error_pct: a.fuel_error_pct,
                fuel_error_before_pct: b.fuel_error_pct,
                fuel_measured_g: a.fuel_measured_g,
                fuel_predicted_g: a.fuel_predicted_g,
                rate_rmse_gps: a.rate_rmse_gps,
                rate_rmse_before_gps: b.rate_rmse_gps,
                checks: figures.get(i).cloned().unwrap_or_default(),
            })
            .collect();
        let leave_one_out = loo.map(|folds| {
            let tests: Vec<FoldReport> = folds
                .iter()
                .map(|f| FoldReport {
                    file: f.outcome.file.clone(),
                    fuel_error_pct: f.outcome.fuel_error_pct,
                    rate_rmse_gps: f.outcome.rate_rmse_gps,
                    params: f.params.iter().cloned().collect(),
                    refusals: f.refusals.clone(),
                })
                .collect();
            LooReport {
                rms_fuel_error_pct: rms(tests.iter().map(|t| t.fuel_error_pct)),
                worst_fuel_error_pct: tests
                    .iter()
                    .map(|t| t.fuel_error_pct.abs())
                    .fold(0.0, f64::max),
                tests,
            }
        });
        Report {
            status: if fit.accepted() {
                "accepted"
            } else {
                "refused"
            }
            .into(),
            reasons: fit.refusals.clone(),
            warnings: fit.warnings.clone(),
            vehicle: fit.vehicle.name.clone(),
            vehicle_source: vehicle_source.to_string(),
            date: today_utc(),
            params: map(&|p| p.value),
            initial: map(&|p| p.initial),
            uncertainty: map(&|p| p.std),
            bounds: fit
                .params
                .iter()
                .map(|p| (p.name.clone(), [p.lo, p.hi]))
                .collect(),
            correlation: Correlation {
                names,
                matrix: fit.correlation.clone(),
            },
            tests,
            rms_fuel_error_pct: fit.rms_after_pct,
            rms_fuel_error_before_pct: fit.rms_before_pct,
            worst_fuel_error_pct: fit
                .after
                .iter()
                .map(|o| o.fuel_error_pct.abs())
                .fold(0.0, f64::max),
            leave_one_out,
            findings: findings.to_vec(),
            weights,
            iterations: fit.iterations,
            evaluations: fit.evaluations,
            stop_reason: fit.stop_reason.clone(),
            autocorrelation: fit.autocorrelation,
            covariance: covariance_note(),
            not_fitted: not_fitted_notes(),
        }
    }

    /// The report of tests that failed their data checks: nothing was fitted.
    pub fn bad_data(findings: &[Finding], vehicle: &str, vehicle_source: &str) -> Report {
        Report {
            status: "bad_data".into(),
            reasons: findings
                .iter()
                .filter(|f| f.severity == crate::calibrate::checks::Severity::Error)
                .map(|f| f.message.clone())
                .collect(),
            warnings: Vec::new(),
            vehicle: vehicle.to_string(),
            vehicle_source: vehicle_source.to_string(),
            date: today_utc(),
            params: BTreeMap::new(),
            initial: BTreeMap::new(),
            uncertainty: BTreeMap::new(),
            bounds: BTreeMap::new(),
            correlation: Correlation {
                names: Vec::new(),
                matrix: Vec::new(),
            },
            tests: Vec::new(),
            rms_fuel_error_pct: f64::NAN,
            rms_fuel_error_before_pct: f64::NAN,
            worst_fuel_error_pct: f64::NAN,
            leave_one_out: None,
            findings: findings.to_vec(),
            weights: [0.0, 0.0],
            iterations: 0,
            evaluations: 0,
            stop_reason: String::new(),
            autocorrelation: 0.0,
            covariance: covariance_note(),
            not_fitted: not_fitted_notes(),
        }
    }

    /// JSON text (NaN written as null).
    pub fn to_json(&self) -> String {
        let v = serde_json::to_value(self).unwrap_or(serde_json::Value::Null);
        serde_json::to_string_pretty(&v).unwrap_or_else(|_| "{}".into()) + "\n"
    }

    /// The text printed on the terminal.
    pub fn human(&self) -> String {
        let mut s = String::new();
        let w = self
            .tests
            .iter()
            .map(|t| t.file.len())
            .chain(
                self.leave_one_out
                    .iter()
                    .flat_map(|l| l.tests.iter().map(|t| t.file.len())),
            )
            .max()
            .unwrap_or(4)
            .max(4);
        s.push_str(&format!(
            "calibration of {} ({}) on {} test{}\n",
            self.vehicle,
            self.vehicle_source,
            self.tests.len(),
            if self.tests.len() == 1 { "" } else { "s" }
        ));
        s.push_str("\nparameters               start          fitted ± uncertainty      bounds\n");
        for (name, v) in &self.params {
            let b = self.bounds.get(name).copied().unwrap_or([f64::NAN; 2]);
            s.push_str(&format!(
                "  {name:<30} {:>10.5} {:>12.5} ± {:<10.5} [{}, {}]\n",
                self.initial.get(name).copied().unwrap_or(f64::NAN),
                v,
                self.uncertainty.get(name).copied().unwrap_or(f64::NAN),
                b[0],
                b[1]
            ));
        }
        let n = &self.correlation.names;
        if n.len() > 1 {
            s.push_str("\ncorrelation\n");
            for (i, row) in self.correlation.matrix.iter().enumerate() {
                s.push_str(&format!("  {:<30}", n[i]));
                for c in row {
                    s.push_str(&format!(" {c:>+6.3}"));
                }
                s.push('\n');
            }
        }
        s.push_str(&format!(
            "\n{:<w$}  fuel error before -> after     rate RMSE before -> after (1 Hz)\n",
            "test"
        ));
        for t in &self.tests {
            s.push_str(&format!(
                "{:<w$}  {:>+8.2} % -> {:>+7.2} %      {:.4} -> {:.4} g/s\n",
                t.file,
                t.fuel_error_before_pct,
                t.fuel_error_pct,
                t.rate_rmse_before_gps,
                t.rate_rmse_gps
            ));
        }
        s.push_str(&format!(
            "{:<w$}  {:>8.2} % -> {:>7.2} %  (RMS over tests; worst {:.2} %; the paper: 2.4 % RMS, worst 5.2 %, on 16 tests)\n",
            "RMS",
            self.rms_fuel_error_before_pct,
            self.rms_fuel_error_pct,
            self.worst_fuel_error_pct
        ));
        if let Some(l) = &self.leave_one_out {
            s.push_str(&format!(
                "\nleave-one-out (fit on the other tests, predict this one)\n{:<w$}  fuel error\n",
                "test"
            ));
            for t in &l.tests {
                s.push_str(&format!("{:<w$}  {:>+8.2} %\n", t.file, t.fuel_error_pct));
                for r in &t.refusals {
                    s.push_str(&format!(
                        "{:<w$}    (the fold's own fit would be refused: {r})\n",
                        ""
                    ));
                }
            }
            s.push_str(&format!(
                "{:<w$}  {:>8.2} %  (RMS out of sample; worst {:.2} %)\n",
                "RMS", l.rms_fuel_error_pct, l.worst_fuel_error_pct
            ));
        }
        s.push_str(&format!(
            "\noptimiser: {} iterations, {} evaluations, {}; 1 Hz residual autocorrelation {:.2}\nuncertainties: {}\n",
            self.iterations, self.evaluations, self.stop_reason, self.autocorrelation, self.covariance
        ));
        for f in &self.findings {
            s.push_str(&format!("warning: {}\n", f.message));
        }
        for x in &self.warnings {
            s.push_str(&format!("warning: {x}\n"));
        }
        if self.status == "accepted" {
            s.push_str("status: accepted\n");
        } else {
            s.push_str(&format!("status: {}\n", self.status));
            for r in &self.reasons {
                s.push_str(&format!("  - {r}\n"));
            }
        }
        s
    }
}

/// Today's date (UTC) from the system clock, `YYYY-MM-DD`.
pub fn today_utc() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (y, m, d) = civil_from_days((secs / 86_400) as i64);
    format!("{y:04}-{m:02}-{d:02}")
}

/// Proleptic Gregorian date of a day count since 1970-01-01 (H. Hinnant's algorithm).
pub fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (if m <= 2 { y + 1 } else { y }, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
        assert_eq!(civil_from_days(19_782), (2024, 2, 29));
        assert_eq!(civil_from_days(-1), (1969, 12, 31));
        assert_eq!(today_utc().len(), 10);
    }
}
