//! FASTSim as truth: every conventional vehicle of FASTSim-2's vehicle database
//! (`../shared/data/fastsim-vehdb`) imports, passes `vehicle check`, and its hot-start UDDS and
//! HWFET fuel economy in fueltwin's simulator is within 10 % of FASTSim's own result for that
//! file (`tests/data/fastsim_vehdb_reference.csv`, made by scripts/fastsim_vehdb_reference.sh
//! with FASTSim 2.1.5 from PyPI).
//!
//! Fuel economy is compared as energy, in miles per gallon of gasoline equivalent at 33.7 kWh
//! per gallon (FASTSim's `mpgge`), from each program's own fuel energy and distance: fueltwin's
//! fuel mass times the vehicle file's lower heating value. A diesel's mpg by volume would differ
//! from its mpgge by the fuels' energy per gallon, which is no error of either model.
//!
//! The command-line tests run the built binary: `vehicle list`, `show`, `new`, `import`
//! (FASTSim-2 and FASTSim 3 files, refusals) and `check` with its exit codes.

use std::path::{Path, PathBuf};
use std::process::Command;

use fueltwin::model::Vehicle;
use fueltwin::sim::{simulate, Cycle, Scenario};
use fueltwin::vehicle::{check, fastsim, import};

/// FASTSim's fuel energy per gallon of gasoline equivalent (J): 33.7 kWh.
const J_PER_GGE: f64 = 33.7 * 3.6e6;
/// Metres per mile.
const M_PER_MILE: f64 = 1609.344;
/// The target: fueltwin within this fraction of FASTSim.
const TOLERANCE: f64 = 0.10;

fn shared() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data")
}

fn vehdb() -> PathBuf {
    shared().join("fastsim-vehdb")
}

/// One row of the reference: file, cycle, FASTSim's mpgge.
fn reference() -> Vec<(String, String, f64)> {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fastsim_vehdb_reference.csv"),
    )
    .expect("reference CSV");
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (f, c, m) = (col("vehicle_file"), col("cycle"), col("mpg"));
    lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let x: Vec<&str> = l.split(',').collect();
            (x[f].to_string(), x[c].to_string(), x[m].parse().unwrap())
        })
        .collect()
}

/// A shared EPA schedule (FASTSim's CSV, as FASTSim was given it).
fn cycle(name: &str) -> Cycle {
    let text = std::fs::read_to_string(shared().join(format!("cycles/{name}.csv"))).unwrap();
    Cycle::parse(&text, name).unwrap()
}

/// fueltwin's hot-start mpgge of `v` over `cyc` (no flow-meter noise: the truth itself).
fn mpgge(v: &Vehicle, cyc: &Cycle) -> f64 {
    let mut sc = Scenario::new(cyc.clone());
    sc.noise_gps = 0.0;
    let r = simulate(v, &sc);
    let fuel_j = r.fuel_true_g / 1000.0 * v.fuel.lhv_j_per_kg;
    (r.distance_m / M_PER_MILE) / (fuel_j / J_PER_GGE)
}

/// The reference's vehicles are every conventional vehicle of the folder (so a vehicle added to
/// the folder without a reference number fails here), and every one imports, passes `check`,
/// and is within 10 % of FASTSim on UDDS and HWFET. Prints the table of errors.
#[test]
fn every_conventional_vehdb_vehicle_is_within_ten_percent_of_fastsim() {
    let refs = reference();
    let mut conventional = Vec::new();
    let mut entries: Vec<PathBuf> = std::fs::read_dir(vehdb())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
        .filter(|p| {
            !p.file_name()
                .unwrap()
                .to_string_lossy()
                .contains("template")
        })
        .collect();
    entries.sort();
    for p in &entries {
        match fastsim::read(p) {
            Ok(f) => conventional.push((p.clone(), f)),
            Err(fastsim::FastsimError::NotConventional { .. }) => {}
            Err(fastsim::FastsimError::Format { message, .. })
                if message.contains("thermal parameter file") => {}
            Err(e) => panic!("{}: {e}", p.display()),
        }
    }
    let mut ref_files: Vec<&str> = refs.iter().map(|r| r.0.as_str()).collect();
    ref_files.dedup();
    let names: Vec<String> = conventional
        .iter()
        .map(|(p, _)| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names, ref_files,
        "the reference must cover exactly the conventional vehicles"
    );
    assert!(names.len() >= 10, "{names:?}");

    let (udds, hwfet) = (cycle("udds"), cycle("hwfet"));
    let mut failures = Vec::new();
    let mut table = String::from(
        "| vehicle file | UDDS FASTSim | UDDS fueltwin | error | HWFET FASTSim | HWFET fueltwin | error |\n| --- | --- | --- | --- | --- | --- | --- |\n",
    );
    let mut sq = Vec::new();
    for ((path, facts), name) in conventional.iter().zip(&names) {
        let (v, _text) =
            import::to_file(facts).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        for msg in check::failures(&v) {
            failures.push(format!("{name}: check: {msg}"));
        }
        table.push_str(&format!("| {name} "));
        for (cname, cyc) in [("udds", &udds), ("hwfet", &hwfet)] {
            let truth = refs
                .iter()
                .find(|r| r.0 == *name && r.1 == cname)
                .unwrap()
                .2;
            let got = mpgge(&v, cyc);
            let err = got / truth - 1.0;
            sq.push(err * err);
            table.push_str(&format!("| {truth:.1} | {got:.1} | {:+.1} % ", 100.0 * err));
            if err.is_nan() || err.abs() > TOLERANCE {
                failures.push(format!(
                    "{name} {cname}: fueltwin {got:.2} mpgge against FASTSim {truth:.2} ({:+.1} %)",
                    100.0 * err
                ));
            }
        }
        table.push_str("|\n");
    }
    let rms = (sq.iter().sum::<f64>() / sq.len() as f64).sqrt();
    eprintln!(
        "{table}\nRMS error {:.1} % over {} runs",
        100.0 * rms,
        sq.len()
    );
    assert!(failures.is_empty(), "{}\n{table}", failures.join("\n"));
}

/// The built binary with `args`, from the repository root.
fn fueltwin(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_fueltwin"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run fueltwin")
}

/// A fresh temporary folder for one test.
fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ft-vehicle-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn code(o: &std::process::Output) -> i32 {
    o.status.code().unwrap_or(-1)
}

fn text(o: &std::process::Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// `list` names the built-in vehicles with a description; `show` prints a built-in file as it
/// is shipped, and names the choices for an unknown name (exit 2).
#[test]
fn list_and_show() {
    let o = fueltwin(&["vehicle", "list"]);
    assert_eq!(code(&o), 0, "{}", text(&o));
    let t = text(&o);
    for name in ["ford-fusion-2011", "toyota-camry-2018"] {
        assert!(t.contains(name), "{t}");
    }
    assert!(
        t.contains("2011 Ford Fusion 2.5 L") && t.contains("1644 kg"),
        "{t}"
    );
    let o = fueltwin(&["vehicle", "show", "ford-fusion-2011"]);
    assert_eq!(code(&o), 0);
    let shipped = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("config/vehicles/ford-fusion-2011.toml"),
    )
    .unwrap();
    assert_eq!(String::from_utf8_lossy(&o.stdout), shipped);
    let o = fueltwin(&["vehicle", "show", "no-such-car"]);
    assert_eq!(code(&o), 2);
    assert!(text(&o).contains("ford-fusion-2011"), "{}", text(&o));
}

/// `new` writes a file in which the given values say so and everything else is an estimate
/// or names a source; the file loads and passes `check`. Bad options are usage errors.
#[test]
fn new_writes_a_commented_template_that_checks() {
    let d = tmp("new");
    let out = d.join("my-car.toml");
    let o = fueltwin(&[
        "vehicle",
        "new",
        "--name",
        "test diesel",
        "--displacement-l",
        "1.6",
        "--transmission",
        "manual",
        "--gears",
        "6",
        "--engine",
        "compression",
        "--mass-kg",
        "1350",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 0, "{}", text(&o));
    let file = std::fs::read_to_string(&out).unwrap();
    assert!(
        file.contains("mass_kg = 1350.0  # given: --mass-kg 1350"),
        "{file}"
    );
    assert!(
        file.contains("kind = \"manual\"  # given: --transmission manual"),
        "{file}"
    );
    assert!(file.contains("kind = \"compression\""), "{file}");
    assert!(
        !file.contains("[torque_converter]"),
        "a manual has no converter\n{file}"
    );
    for line in file.lines().filter(|l| l.contains(" = ")) {
        assert!(line.contains('#'), "no source on `{line}`");
    }
    let v = fueltwin::config::catalogue::vehicle_file(&out).unwrap();
    assert_eq!(v.gears(), 6);
    assert_eq!(v.fuel.density_kg_per_l, 0.832);
    let o = fueltwin(&["vehicle", "check", out.to_str().unwrap()]);
    assert_eq!(code(&o), 0, "{}", text(&o));
    assert!(text(&o).contains("engine speed at 100 km/h in top gear"));

    // To standard output by default; the one-line summary on standard error.
    let o = fueltwin(&[
        "vehicle",
        "new",
        "--power-kw",
        "90",
        "--transmission",
        "cvt",
    ]);
    assert_eq!(code(&o), 0, "{}", text(&o));
    let cvt = Vehicle::from_toml(&String::from_utf8_lossy(&o.stdout), "stdout").unwrap();
    assert_eq!(cvt.gears(), 2);
    assert!(cvt.torque_converter.is_some());

    for (args, why) in [
        (vec!["vehicle", "new"], "--displacement-l or --power-kw"),
        (
            vec!["vehicle", "new", "--power-kw", "90", "--mass-kg", "10"],
            "mass-kg",
        ),
        (
            vec!["vehicle", "new", "--power-kw", "90", "--gears", "40"],
            "--gears",
        ),
        (
            vec!["vehicle", "new", "--power-kw", "90", "--ratios", "1.0,2.0"],
            "fall",
        ),
    ] {
        let o = fueltwin(&args);
        assert_eq!(code(&o), 2, "{args:?}: {}", text(&o));
        assert!(text(&o).contains(why), "{args:?}: {}", text(&o));
    }
}

/// A FASTSim-2 and a FASTSim 3 file of the same car import to the same vehicle; the fit and
/// the file's keys are named as sources.
#[test]
fn fastsim2_and_fastsim3_files_of_one_car_agree() {
    let d = tmp("import");
    let two = d.join("two.toml");
    let three = d.join("three.toml");
    let v2 = vehdb().join("2012_Ford_Fusion.yaml");
    let o = fueltwin(&[
        "vehicle",
        "import",
        "--fastsim",
        v2.to_str().unwrap(),
        "--out",
        two.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 0, "{}", text(&o));
    let o = fueltwin(&[
        "vehicle",
        "import",
        "--fastsim",
        "tests/data/fastsim3/2012_Ford_Fusion.yaml",
        "--out",
        three.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 0, "{}", text(&o));
    let (a, b) = (
        fueltwin::config::catalogue::vehicle_file(&two).unwrap(),
        fueltwin::config::catalogue::vehicle_file(&three).unwrap(),
    );
    assert_eq!(a, b);
    assert_eq!(a.body.mass_kg, 1644.2724500334996);
    assert_eq!(a.body.wheel_inertia_kg_m2, 0.82 * 4.0);
    assert_eq!(a.accessories.alternator_w, 700.0);
    let file = std::fs::read_to_string(&three).unwrap();
    assert!(
        file.contains("# fit to FASTSim 2012_Ford_Fusion.yaml"),
        "{file}"
    );
    assert!(
        file.contains("trans_eff") || file.contains("transmission.eff_interp 0.875"),
        "{file}"
    );
    // FASTSim 3's own conventional resource imports and checks too.
    let pac = d.join("pacifica.toml");
    let o = fueltwin(&[
        "vehicle",
        "import",
        "--fastsim",
        "tests/data/fastsim3/2026_Chrysler_Pacifica_Select.yaml",
        "--out",
        pac.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 0, "{}", text(&o));
    let o = fueltwin(&["vehicle", "check", pac.to_str().unwrap()]);
    assert_eq!(code(&o), 0, "{}", text(&o));
}

/// Hybrids are refused with the file and the powertrain named (exit 3), a file that is no
/// vehicle is a usage error (2), a missing file an I/O error (4); --epa-test-car is declared
/// but not yet wired (2), and one source is required.
#[test]
fn import_refusals_and_their_exit_codes() {
    let prius2 = vehdb().join("2016_TOYOTA_Prius_Two.yaml");
    let thrml = vehdb().join("2012_Ford_Fusion_thrml.yaml");
    for (file, want, words) in [
        (
            prius2.to_str().unwrap(),
            3,
            vec!["2016_TOYOTA_Prius_Two.yaml", "HEV", "hybrid"],
        ),
        (
            "tests/data/fastsim3/2016_TOYOTA_Prius_Two.yaml",
            3,
            vec!["2016_TOYOTA_Prius_Two.yaml", "HEV"],
        ),
        (thrml.to_str().unwrap(), 2, vec!["thermal parameter file"]),
        ("tests/data/no-such-file.yaml", 4, vec!["no-such-file.yaml"]),
    ] {
        let o = fueltwin(&["vehicle", "import", "--fastsim", file, "--out", "-"]);
        assert_eq!(code(&o), want, "{file}: {}", text(&o));
        for w in words {
            assert!(text(&o).contains(w), "{file}: `{w}` in {}", text(&o));
        }
        assert!(o.stdout.is_empty(), "nothing written for a refused file");
    }
    let o = fueltwin(&[
        "vehicle",
        "import",
        "--epa-test-car",
        "x.csv",
        "--match",
        "Camry",
        "--out",
        "-",
    ]);
    assert_eq!(code(&o), 4, "{}", text(&o));
    assert!(text(&o).contains("x.csv"), "{}", text(&o));
    let o = fueltwin(&["vehicle", "import", "--out", "-"]);
    assert_eq!(code(&o), 2);
    let o = fueltwin(&[
        "vehicle",
        "import",
        "--fastsim",
        "a.yaml",
        "--epa-test-car",
        "b.csv",
        "--out",
        "-",
    ]);
    assert_eq!(code(&o), 2, "exactly one source");
}

/// `check` refuses an implausible vehicle with exit 5 and says what is off.
#[test]
fn check_refuses_an_implausible_vehicle() {
    let d = tmp("check");
    let shipped = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("config/vehicles/ford-fusion-2011.toml"),
    )
    .unwrap();
    let bad = shipped.replace("final_drive_ratio = 3.07", "final_drive_ratio = 9.5");
    assert_ne!(bad, shipped);
    let p = d.join("bad.toml");
    std::fs::write(&p, bad).unwrap();
    let o = fueltwin(&["vehicle", "check", p.to_str().unwrap()]);
    assert_eq!(code(&o), 5, "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains("engine speed at 100 km/h") && t.contains("final_drive_ratio"),
        "{t}"
    );
    assert!(t.contains("OFF"), "{t}");
    let o = fueltwin(&["vehicle", "check", "ford-fusion-2011"]);
    assert_eq!(code(&o), 0, "{}", text(&o));
}

/// The converter of a completed vehicle is sized to its engine: the stall speed K·√T_max
/// relative to the rated speed is the Fusion's whatever the engine, so a truck's converter does
/// not slip past its rated speed at launch.
#[test]
fn converter_capacity_follows_the_engine() {
    let fusion = fueltwin::config::catalogue::vehicle(Some("ford-fusion-2011")).unwrap();
    let tc = fusion.torque_converter.as_ref().unwrap();
    let base = tc.k_factor * fusion.engine.max_torque_nm.sqrt() / fusion.engine.max_power_rpm;
    for file in ["Line_Haul_Conv.yaml", "2016_TOYOTA_Corolla_4cyl_2WD.yaml"] {
        let facts = fastsim::read(&vehdb().join(file)).unwrap();
        let (v, _) = import::to_file(&facts).unwrap();
        let k = v.torque_converter.as_ref().unwrap().k_factor;
        let rel = k * v.engine.max_torque_nm.sqrt() / v.engine.max_power_rpm;
        assert!((rel / base - 1.0).abs() < 1e-9, "{file}: {rel} vs {base}");
    }
}
