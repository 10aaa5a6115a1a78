//! Calibration: on the real ANL D3 dynamometer files of a 2018 Camry (fitted errors, leave-one-out,
//! the written vehicle file), on simulated tests with a known truth (the fit recovers it within
//! its reported uncertainty, and refuses what the data cannot identify), and on bad data (caught
//! and named, not fitted).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use fueltwin::calibrate::checks::{check_test, errors};
use fueltwin::calibrate::objective::TestCase;
use fueltwin::calibrate::params::parse_list;
use fueltwin::calibrate::{fit, CalibrateError, CalibrationOptions};
use fueltwin::config::catalogue;
use fueltwin::estimator::EstimatorConfig;
use fueltwin::model::Vehicle;
use fueltwin::replay::{load_trace, ReplayOptions};
use fueltwin::sim::{simulate, to_trace, Cycle, Scenario};

const D3: &str = "../shared/data/dyno/anl-d3-2018-camry";
const D3_FILES: [&str; 3] = ["61811012.csv", "61811013.csv", "61811014.csv"];

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fueltwin"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fueltwin-cal-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn run(args: &[&str]) -> (bool, String) {
    let out = bin().args(args).output().unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    (out.status.success(), text)
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn d3(file: &str) -> String {
    format!("{D3}/{file}")
}

/// `calibrate` on the three D3 files with `vehicle` at 22 °C, leave-one-out on, the report to
/// `js`, and `extra` options.
fn calibrate_d3(vehicle: &str, js: &Path, extra: &[&str]) -> (bool, String) {
    let files: Vec<String> = D3_FILES.iter().map(|f| d3(f)).collect();
    let mut args: Vec<&str> = vec!["calibrate"];
    args.extend(files.iter().map(String::as_str));
    args.extend([
        "--vehicle",
        vehicle,
        "--inputs",
        "anl-d3",
        "--ambient-c",
        "22",
    ]);
    args.extend(["--validate", "--json", js.to_str().unwrap()]);
    args.extend(extra);
    run(&args)
}

/// The three D3 tests (hot UDDS, HWFET×2, US06×2) with the uncalibrated Camry: the calibrated
/// fuel error of each, the RMS over the three, leave-one-out, and the vehicle file written.
///
/// Measured on this machine: uncalibrated UDDS +23.30 %, HWFET +19.06 %, US06 +2.32 %;
/// calibrated −0.02 %, +1.13 %, −3.69 % (RMS 2.23 %, against the paper's 2.4 % on 16 tests);
/// leave-one-out +1.13 %, +2.29 %, −12.32 % (RMS 7.26 %): fitted on the gentler UDDS and HWFET,
/// the model underpredicts the hard US06 by 12 %. The bounds asserted are those figures with a
/// small margin.
#[test]
fn d3_camry_calibration_and_leave_one_out() {
    let js = tmp("d3.json");
    let out = tmp("camry-calibrated.toml");
    let files: Vec<String> = D3_FILES.iter().map(|f| d3(f)).collect();
    let (ok, text) = calibrate_d3(
        "toyota-camry-2018",
        &js,
        &["--write-vehicle", out.to_str().unwrap()],
    );
    println!("{text}");
    assert!(ok, "calibrate failed:\n{text}");
    let r = json(&js);
    assert_eq!(r["status"], "accepted", "{text}");
    // The fixed fields.
    let params = r["params"].as_object().unwrap();
    assert_eq!(params.len(), 3, "{params:?}");
    let tests = r["tests"].as_array().unwrap();
    assert_eq!(tests.len(), 3);
    let mut errs = Vec::new();
    for (t, f) in tests.iter().zip(&files) {
        assert_eq!(t["file"].as_str().unwrap(), f);
        let e = t["fuel_error_pct"].as_f64().unwrap();
        let before = t["fuel_error_before_pct"].as_f64().unwrap();
        assert!(e.abs() < before.abs().max(4.0), "{f}: {before} -> {e}");
        assert!(e.abs() < 4.0, "{f}: calibrated fuel error {e} %");
        errs.push(e);
    }
    let rms = r["rms_fuel_error_pct"].as_f64().unwrap();
    let rms_check = (errs.iter().map(|e| e * e).sum::<f64>() / 3.0).sqrt();
    assert!((rms - rms_check).abs() < 1e-9);
    assert!(
        rms < 2.5,
        "RMS over the D3 tests {rms} % (the paper: 2.4 %)"
    );
    assert!(r["rms_fuel_error_before_pct"].as_f64().unwrap() > 15.0);
    // Uncertainties and correlation are reported for every parameter.
    for (name, v) in params {
        let sd = r["uncertainty"][name].as_f64().unwrap();
        assert!(
            sd > 0.0 && sd < 0.2 * v.as_f64().unwrap().abs(),
            "{name}: ± {sd}"
        );
    }
    assert_eq!(r["correlation"]["matrix"].as_array().unwrap().len(), 3);
    // Leave-one-out: out of sample, honestly worse.
    let loo = &r["leave_one_out"];
    let folds = loo["tests"].as_array().unwrap();
    assert_eq!(folds.len(), 3);
    let loo_rms = loo["rms_fuel_error_pct"].as_f64().unwrap();
    assert!(loo_rms < 8.0, "leave-one-out RMS {loo_rms} %");
    for f in folds {
        assert!(f["fuel_error_pct"].as_f64().unwrap().abs() < 13.0, "{f}");
    }

    // The vehicle file: the original's comments kept, a header saying when and on what, and
    // a replay with it reproduces the calibrated error.
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.starts_with("# --- fueltwin calibrate"), "{text}");
    assert!(text.contains("61811012.csv"));
    assert!(
        text.contains("Toyota UA80E published ratios"),
        "comments kept"
    );
    let eta_line = text
        .lines()
        .find(|l| l.starts_with("indicated_efficiency"))
        .unwrap();
    assert!(
        eta_line.contains("calibrated ") && eta_line.contains("(was 0.4)"),
        "{eta_line}"
    );
    let v = fueltwin::config::catalogue::vehicle_file(&out).unwrap();
    let fitted = params["engine.indicated_efficiency"].as_f64().unwrap();
    assert!((v.engine.indicated_efficiency - fitted).abs() < 1e-5);
    let sj = tmp("d3-udds-replay.json");
    let (ok, rt) = run(&[
        "replay",
        &files[0],
        "--vehicle",
        out.to_str().unwrap(),
        "--inputs",
        "anl-d3",
        "--ambient-c",
        "22",
        "--summary-json",
        sj.to_str().unwrap(),
    ]);
    assert!(ok, "{rt}");
    let replayed = json(&sj)["fuel_error_pct"].as_f64().unwrap();
    assert!(
        (replayed - errs[0]).abs() < 0.05,
        "replay with the written file {replayed} % vs calibrated {} %",
        errs[0]
    );
}

/// Simulated UDDS, HWFET and US06 of a truth Fusion whose indicated efficiency and friction
/// differ from the nominal file, with flow-meter noise: loaded once, shared by the tests.
fn simulated() -> &'static (Vehicle, Vehicle, Vec<TestCase>) {
    static S: OnceLock<(Vehicle, Vehicle, Vec<TestCase>)> = OnceLock::new();
    S.get_or_init(|| {
        let nominal = catalogue::vehicle(Some("ford-fusion-2011")).unwrap();
        let mut truth = nominal.clone();
        truth
            .set_param("engine.indicated_efficiency", TRUE_ETA)
            .unwrap();
        truth
            .set_param("engine.friction_scale", TRUE_FRICTION)
            .unwrap();
        let tests = ["udds", "hwfet", "us06"]
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let mut sc = Scenario::new(Cycle::named(c).unwrap());
                sc.noise_gps = 0.05;
                sc.seed = 11 + i as u64;
                let r = simulate(&truth, &sc);
                TestCase {
                    file: format!("sim-{c}.csv"),
                    trace: to_trace(&r.records, &format!("sim-{c}.csv"), &[]),
                    opts: ReplayOptions {
                        config: EstimatorConfig {
                            default_ambient_c: sc.ambient_c,
                            ..Default::default()
                        },
                        ..Default::default()
                    },
                }
            })
            .collect();
        (nominal, truth, tests)
    })
}

const TRUE_ETA: f64 = 0.385;
const TRUE_FRICTION: f64 = 0.8;

/// From the nominal file (η_i 0.36, friction 1.0), the fit finds the truth (0.385, 0.8) and a
/// road-load scale of 1, each within three of its reported standard uncertainties, and the
/// fuel of each test to the noise.
#[test]
fn simulated_tests_recover_the_truth_within_the_uncertainty() {
    let (nominal, _truth, tests) = simulated();
    let params = parse_list(
        "engine.indicated_efficiency,engine.friction_scale,road_load_scale",
        nominal,
    )
    .unwrap();
    for t in tests {
        let (f, _) = check_test(t, nominal);
        assert!(errors(&f).is_empty(), "{f:?}");
    }
    let f = fit(tests, nominal, &params, &CalibrationOptions::default()).unwrap();
    assert!(f.accepted(), "{:?}", f.refusals);
    for (p, truth) in f.params.iter().zip([TRUE_ETA, TRUE_FRICTION, 1.0]) {
        println!(
            "{}: start {} fitted {:.5} ± {:.5}, truth {truth} ({:+.2} σ)",
            p.name,
            p.initial,
            p.value,
            p.std,
            (p.value - truth) / p.std
        );
        assert!(
            (p.value - truth).abs() < 3.0 * p.std,
            "{}: {} ± {} vs truth {truth}",
            p.name,
            p.value,
            p.std
        );
        assert!(
            p.std < 0.02 * truth,
            "{}: ± {} is not informative",
            p.name,
            p.std
        );
    }
    assert!(
        f.rms_before_pct > 3.0,
        "the start vehicle is off: {}",
        f.rms_before_pct
    );
    for o in &f.after {
        assert!(
            o.fuel_error_pct.abs() < 0.2,
            "{}: {} %",
            o.file,
            o.fuel_error_pct
        );
    }
}

/// Fits `list` on the first `n` simulated tests, which must be refused, and returns the reasons.
fn refusals(list: &str, n: usize) -> Vec<String> {
    let (nominal, _, tests) = simulated();
    let params = parse_list(list, nominal).unwrap();
    let f = fit(
        &tests[..n],
        nominal,
        &params,
        &CalibrationOptions::default(),
    )
    .unwrap();
    println!("{list}: {:#?}", f.refusals);
    assert!(!f.accepted(), "{list}: accepted");
    f.refusals
}

/// Drag coefficient and frontal area enter the road load only as their product Cd·A: fitting
/// both, the fit says the tests cannot tell them apart and refuses, rather than report numbers.
#[test]
fn an_unidentifiable_pair_is_refused_with_the_reason() {
    let n = simulated().2.len();
    let r = refusals(
        "engine.indicated_efficiency,body.drag_coefficient,body.frontal_area_m2:1.5:3.0",
        n,
    );
    assert!(
        r.iter().any(|r| r.contains("body.drag_coefficient")
            && r.contains("body.frontal_area_m2")
            && (r.contains("cannot tell them apart") || r.contains("does not depend"))),
        "{r:?}"
    );
}

/// A parameter the fuel does not depend on at all (the head wind, with the wind effect off):
/// refused as unidentifiable.
#[test]
fn a_parameter_without_influence_is_refused() {
    let r = refusals(
        "engine.indicated_efficiency,effects.wind.headwind_kph:-30:30",
        1,
    );
    assert!(
        r.iter().any(|r| r.contains("effects.wind.headwind_kph")),
        "{r:?}"
    );
}

/// A parameter pushed to its bound is refused: fit the Fusion's friction with bounds that
/// exclude the truth (0.8).
#[test]
fn a_parameter_at_its_bound_is_refused() {
    let r = refusals(
        "engine.indicated_efficiency,engine.friction_scale:1.0:1.5",
        2,
    );
    assert!(
        r.iter()
            .any(|r| r.contains("engine.friction_scale") && r.contains("lower bound")),
        "{r:?}"
    );
}

/// Heat capacities on hot-start tests without temperatures: refused before fitting, saying why.
#[test]
fn thermal_capacitances_are_not_fitted_on_hot_starts() {
    let v = catalogue::vehicle(Some("toyota-camry-2018")).unwrap();
    let map = catalogue::column_map(Some("anl-d3")).unwrap();
    let file = d3(D3_FILES[0]);
    let test = TestCase {
        file: file.clone(),
        trace: load_trace(Path::new(&file), &map, &v).unwrap(),
        opts: ReplayOptions {
            config: EstimatorConfig {
                default_ambient_c: 22.0,
                ..Default::default()
            },
            ..Default::default()
        },
    };
    let params = parse_list(
        "engine.indicated_efficiency,thermal.engine_capacitance_j_per_k",
        &v,
    )
    .unwrap();
    match fit(&[test], &v, &params, &CalibrationOptions::default()) {
        Err(CalibrateError::Unidentifiable(why)) => {
            assert!(why.contains("hot start"), "{why}");
            assert!(why.contains("thermal.engine_capacitance_j_per_k"), "{why}");
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
}

/// Rows of the D3 UDDS file: (time s, fuel cm3/s, speed mph).
fn d3_rows() -> Vec<(f64, f64, f64)> {
    let text = std::fs::read_to_string(d3(D3_FILES[0])).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let c: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            (c[0], c[1], c[2])
        })
        .collect()
}

fn write_d3(name: &str, rows: &[(f64, f64, f64)]) -> PathBuf {
    let p = tmp(name);
    let mut s = String::from("Time[s],Eng_FuelFlow_Direct_DI[ccps],Dyno_Spd[mph]\n");
    for (t, f, v) in rows {
        s.push_str(&format!("{t},{f},{v}\n"));
    }
    std::fs::write(&p, s).unwrap();
    p
}

fn calibrate_err(file: &Path, good: &Path, inputs: Option<&str>) -> String {
    let js = tmp(&format!(
        "{}.json",
        file.file_stem().unwrap().to_string_lossy()
    ));
    let good = good.to_str().unwrap();
    let mut args = vec![
        "calibrate",
        good,
        file.to_str().unwrap(),
        "--vehicle",
        "toyota-camry-2018",
        "--ambient-c",
        "22",
        "--json",
        js.to_str().unwrap(),
    ];
    if let Some(m) = inputs {
        args.extend(["--inputs", m]);
    }
    let (ok, text) = run(&args);
    assert!(!ok, "a bad test was fitted:\n{text}");
    let r = json(&js);
    assert_eq!(r["status"], "bad_data");
    let reasons = r["reasons"].as_array().unwrap();
    assert!(!reasons.is_empty());
    for reason in reasons {
        assert!(
            reason.as_str().unwrap().contains(file.to_str().unwrap()),
            "{reason}"
        );
    }
    assert!(!text.contains(good), "the good file is not blamed:\n{text}");
    text
}

/// A test with 40 s of rows missing: the stretch around the gap is left out of the fit, named
/// with the file and the times, and the rest of the test is fitted.
#[test]
fn a_gap_is_left_out_and_named() {
    let rows: Vec<_> = d3_rows()
        .into_iter()
        .filter(|r| !(300.0..340.0).contains(&r.0))
        .collect();
    let f = write_d3("gap.csv", &rows);
    let good = d3(D3_FILES[1]);
    let (ok, text) = run(&[
        "calibrate",
        &good,
        f.to_str().unwrap(),
        "--vehicle",
        "toyota-camry-2018",
        "--ambient-c",
        "22",
        "--inputs",
        "anl-d3",
    ]);
    assert!(ok, "a test with a gap is refused:\n{text}");
    assert!(
        text.contains(&format!(
            "{}: 1 stretch around gaps left out of the fit: t = 299.0 to 350.0 s (speed, fuel rate: no sample for 41.0 s)",
            f.display()
        )),
        "{text}"
    );
}

/// A speed signal that freezes at 31.2 mph for a minute while the car goes on: caught.
#[test]
fn a_frozen_speed_signal_is_caught_and_named() {
    let rows: Vec<_> = d3_rows()
        .into_iter()
        .map(|(t, f, v)| {
            if (200.0..=260.0).contains(&t) {
                (t, f, 31.2)
            } else {
                (t, f, v)
            }
        })
        .collect();
    let f = write_d3("frozen.csv", &rows);
    let text = calibrate_err(&f, Path::new(&d3(D3_FILES[1])), Some("anl-d3"));
    assert!(text.contains("frozen"), "{text}");
    assert!(text.contains("50.21 km/h for 60 s"), "{text}");
}

/// A speed that reads 0 for the second half of the test while fuel flows as in driving.
#[test]
fn a_speed_stuck_at_zero_is_caught() {
    let rows: Vec<_> = d3_rows()
        .into_iter()
        .map(|(t, f, v)| if t >= 700.0 { (t, f, 0.0) } else { (t, f, v) })
        .collect();
    let f = write_d3("stuck-zero.csv", &rows);
    let text = calibrate_err(&f, Path::new(&d3(D3_FILES[1])), Some("anl-d3"));
    assert!(text.contains("reads 0 for"), "{text}");
}

/// The D3 file `name` as canonical CSV (km/h, g/s), its fuel multiplied by `factor` from cm3/s.
fn write_canonical(name: &str, source: &str, factor: f64) -> PathBuf {
    let p = tmp(name);
    let text = std::fs::read_to_string(d3(source)).unwrap();
    let mut s = String::from("time_s,speed_kph,fuel_rate_gps\n");
    for l in text.lines().skip(1) {
        let c: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        s.push_str(&format!("{},{},{}\n", c[0], c[2] * 1.609344, c[1] * factor));
    }
    std::fs::write(&p, s).unwrap();
    p
}

/// Fuel flow logged in L/h but read as g/s (canonical CSV): idle flow, cycle efficiency and the
/// model ratio all say so, and the hint names the likely unit.
#[test]
fn fuel_in_litres_per_hour_read_as_grams_per_second_is_caught() {
    let good = write_canonical("good-hwfet.csv", D3_FILES[1], 0.743);
    let bad = write_canonical("lph.csv", D3_FILES[0], 3.6);
    let text = calibrate_err(&bad, &good, None);
    assert!(text.contains("at standstill"), "{text}");
    assert!(text.contains("cycle efficiency"), "{text}");
    assert!(text.contains("L/h read as g/s"), "{text}");
}

/// Fuel flow in kg/h read as g/s: the same checks catch it.
#[test]
fn fuel_in_kilograms_per_hour_read_as_grams_per_second_is_caught() {
    let good = write_canonical("good-hwfet-2.csv", D3_FILES[1], 0.743);
    let bad = write_canonical("kgph.csv", D3_FILES[0], 0.743 * 3.6);
    let text = calibrate_err(&bad, &good, None);
    assert!(text.contains("kg/h read as g/s"), "{text}");
}

/// Leave-one-out needs two tests; asking with one is an error that says so.
#[test]
fn validate_needs_two_tests() {
    let (ok, text) = run(&[
        "calibrate",
        &d3(D3_FILES[0]),
        "--vehicle",
        "toyota-camry-2018",
        "--inputs",
        "anl-d3",
        "--validate",
    ]);
    assert!(!ok);
    assert!(text.contains("at least two tests"), "{text}");
}

/// Fuel flow in cm3/s read as g/s: only 1/density (1.35 times) too much, which no data check can
/// tell from an engine that is less efficient than its file says. The fit drives the indicated
/// efficiency to its lower physical bound, refuses, and points at the unit.
#[test]
fn fuel_in_cubic_centimetres_per_second_read_as_grams_per_second_is_refused() {
    let files: Vec<PathBuf> = D3_FILES
        .iter()
        .map(|f| write_canonical(&format!("ccps-{f}"), f, 1.0))
        .collect();
    let js = tmp("ccps.json");
    let mut args = vec!["calibrate"];
    args.extend(files.iter().map(|p| p.to_str().unwrap()));
    args.extend([
        "--vehicle",
        "toyota-camry-2018",
        "--ambient-c",
        "22",
        "--json",
        js.to_str().unwrap(),
    ]);
    let (ok, text) = run(&args);
    assert!(!ok, "fitted:\n{text}");
    let r = json(&js);
    assert_eq!(r["status"], "refused", "{text}");
    let reasons = r["reasons"].to_string();
    assert!(
        reasons.contains("engine.indicated_efficiency") && reasons.contains("cm3/s read as g/s"),
        "{reasons}"
    );
}

/// The same three D3 tests with the Camry whose indicated efficiency is a map (FASTSim's
/// spark-ignition curve as its shape) and with full-load enrichment (estimates, not fitted):
/// `config/vehicles/toyota-camry-2018-map.toml`, with the shift schedule's hard-driving hold
/// (`shift.hold_time_constant_s` = 10 s, an estimate put in the file before it was measured).
/// The load dependence the Willans line lacks and the gear a hard-driven automatic holds bring
/// leave-one-out down and keep every fold's fit off its bounds.
///
/// Measured on this machine: calibrated −0.43 %, −0.50 %, −1.20 % (RMS 0.79 %); leave-one-out
/// −2.52 %, −0.89 %, −3.70 % (RMS 2.64 %, from 5.51 % without the hold and 7.26 % with the
/// Willans line): the target of 4 % is met, its goal of 2.4 % not quite. The bounds
/// asserted are the (in sample 2.4 %, leave-one-out 4 %), not the figures.
#[test]
fn d3_camry_with_an_efficiency_map_does_better_out_of_sample() {
    let js = tmp("d3-map.json");
    let (ok, text) = calibrate_d3("config/vehicles/toyota-camry-2018-map.toml", &js, &[]);
    println!("{text}");
    assert!(ok, "calibrate failed:\n{text}");
    let r = json(&js);
    assert_eq!(r["status"], "accepted", "{text}");
    let rms = r["rms_fuel_error_pct"].as_f64().unwrap();
    assert!(rms <= 2.4, "in-sample RMS {rms} %");
    let loo = &r["leave_one_out"];
    let loo_rms = loo["rms_fuel_error_pct"].as_f64().unwrap();
    assert!(loo_rms <= 4.0, "leave-one-out RMS {loo_rms} %");
    // No fold's own fit would be refused (a parameter at its bound among them).
    assert!(
        !text.contains("would be refused"),
        "a fold's fit at a bound:\n{text}"
    );
}
