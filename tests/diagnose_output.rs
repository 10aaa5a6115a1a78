//! What `diagnose` and `simulate` write: the vehicle file `diagnose --write-vehicle` hands back
//! (the input's text with what was found, so the next replay is as good as the input's), the
//! HTML report (every trip with a gap plotted, bars by RMSE, small enough to mail), and a
//! simulated log a real logger could have recorded (torque within the engine's range, a flow
//! meter that never reads negative).

use std::path::{Path, PathBuf};
use std::process::Command;

use fueltwin::model::engine::{friction_power_w, max_power_w, viscosity_factor, EngineConstants};
use fueltwin::model::Vehicle;
use fueltwin::replay::load_trace;
use fueltwin::signals::ColumnMap;
use fueltwin::sim::{simulate, write_csv, Cycle, Scenario};

const FUSION: &str = "config/vehicles/ford-fusion-2011.toml";

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fueltwin"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ft-diagnose-output-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn ok(c: &mut Command) -> String {
    let out = c.output().unwrap();
    assert!(
        out.status.success(),
        "{:?}: {}{}",
        c,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Trip fuel error (%) of `replay FILE --vehicle V`.
fn replay_error_pct(trip: &Path, vehicle: &str) -> f64 {
    let s = tmp(&format!(
        "summary-{}.json",
        Path::new(vehicle).file_stem().unwrap().to_string_lossy()
    ));
    ok(bin()
        .arg("replay")
        .arg(trip)
        .args(["--vehicle", vehicle, "--summary-json"])
        .arg(&s));
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&s).unwrap()).unwrap();
    j["fuel_error_pct"].as_f64().unwrap()
}

/// An SC03 A/C trip at 35 °C diagnosed from the baseline: the written vehicle replays the trip
/// as well as the input vehicle does, keeps every comment of the input, and keeps on what the
/// input had on (the baseline is an analysis choice, not a change to the vehicle).
#[test]
fn written_vehicle_is_the_input_with_what_was_found() {
    let trip = tmp("sc03-ac.csv");
    ok(bin()
        .args([
            "simulate",
            "--cycle",
            "sc03",
            "--ambient-c",
            "35",
            "--ac",
            "--out",
        ])
        .arg(&trip));
    let v2 = tmp("v2.toml");
    let said = ok(bin()
        .arg("diagnose")
        .arg(&trip)
        .args(["--vehicle", FUSION, "--baseline", "--write-vehicle"])
        .arg(&v2));
    assert!(said.contains("comments kept"), "{said}");
    let e_in = replay_error_pct(&trip, FUSION);
    let e_out = replay_error_pct(&trip, v2.to_str().unwrap());
    println!("replay error: input {e_in:+.3} %, written {e_out:+.3} %");
    assert!(
        (e_out - e_in).abs() < 0.3,
        "replay error {e_out:+.2} % with the written file, {e_in:+.2} % with the input"
    );
    let original = std::fs::read_to_string(FUSION).unwrap();
    let written = std::fs::read_to_string(&v2).unwrap();
    for line in original.lines() {
        if let Some(h) = line.find('#') {
            let comment = line[h + 1..].trim();
            assert!(
                written.contains(comment),
                "the comment `{comment}` of the input is lost:\n{written}"
            );
        }
    }
    let input = Vehicle::load(Path::new(FUSION)).unwrap();
    let out = Vehicle::load(&v2).unwrap();
    for e in input.effects.active() {
        assert!(
            out.effects.enabled(e),
            "{e} was on in the input, off in the output"
        );
    }
    assert!(written.contains("diagnosed "), "{written}");
    // A built-in vehicle given by name is written from its built-in text.
    let v3 = tmp("v3.toml");
    let dir = tmp("elsewhere");
    std::fs::create_dir_all(&dir).unwrap();
    ok(bin()
        .current_dir(&dir)
        .arg("diagnose")
        .arg(&trip)
        .args([
            "--vehicle",
            "ford-fusion-2011",
            "--baseline",
            "--write-vehicle",
        ])
        .arg(&v3));
    let written3 = std::fs::read_to_string(&v3).unwrap();
    assert!(
        written3.contains("# FASTSim 2012_Ford_Fusion.yaml"),
        "{written3}"
    );
    assert_eq!(Vehicle::load(&v3).unwrap(), out);
}

/// UDDS then US06: the engine torque written lies between the motoring friction torque and the
/// full-load torque at each step's engine speed, so the replay has nothing to reject; the flow
/// meter never reads negative, and where the flow is well above the noise the noise keeps its
/// standard deviation.
#[test]
fn simulated_log_is_what_a_logger_could_record() {
    let v = Vehicle::load(Path::new(FUSION)).unwrap();
    let mut sc = Scenario::new(Cycle::concat(&[
        Cycle::named("udds").unwrap(),
        Cycle::named("us06").unwrap(),
    ]));
    sc.start_c = Some(0.0);
    sc.ambient_c = 0.0;
    let r = simulate(&v, &sc);
    let k = EngineConstants::new(&v.engine);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for rec in &r.records {
        let w = rec.engine_rpm * std::f64::consts::PI / 30.0;
        let t = rec.engine_torque_nm;
        lo = lo.min(t);
        hi = hi.max(t);
        if w > 1.0 {
            let friction =
                friction_power_w(&v.engine, w, viscosity_factor(&v.engine, &k, rec.oil_c)) / w;
            let full = max_power_w(&v.engine, &k, w) / w;
            assert!(
                t >= -friction - 1e-6 && t <= full + 1e-6,
                "{} s: {t} N·m at {} rpm, outside [-{friction}, {full}]",
                rec.time_s,
                rec.engine_rpm
            );
        }
    }
    println!("engine torque {lo:.1} .. {hi:.1} N·m");
    assert!(hi <= v.engine.max_torque_nm + 1e-9);
    assert!(lo > -100.0, "{lo}");
    let negative = r.records.iter().filter(|x| x.fuel_rate_gps < 0.0).count();
    assert_eq!(negative, 0, "{negative} negative flow-meter readings");
    let noise: Vec<f64> = r
        .records
        .iter()
        .filter(|x| x.fuel_true_gps > 5.0 * sc.noise_gps)
        .map(|x| x.fuel_rate_gps - x.fuel_true_gps)
        .collect();
    let sd = (noise.iter().map(|n| n * n).sum::<f64>() / noise.len() as f64).sqrt();
    assert!((sd / sc.noise_gps - 1.0).abs() < 0.05, "noise {sd} g/s");

    let csv = tmp("udds-us06.csv");
    write_csv(&r.records, &mut std::fs::File::create(&csv).unwrap()).unwrap();
    let trace = load_trace(&csv, &ColumnMap::canonical(), &v).unwrap();
    assert!(trace.warnings.is_empty(), "{:?}", trace.warnings);
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(!text
        .lines()
        .skip(1)
        .any(|l| l.ends_with(",-0.000000")
            || l.rsplit(',').next().is_some_and(|f| f.starts_with('-'))));
}
