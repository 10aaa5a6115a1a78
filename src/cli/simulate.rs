//! `fueltwin simulate`: a synthetic trip to canonical CSV or a candump log.

use std::io::BufWriter;

use anyhow::Context;

use crate::cli::args::SimulateArgs;
use crate::cli::resolve;
use crate::sim::{simulate, write_csv, Cycle, Scenario};

/// Builds the scenario from the arguments.
pub fn scenario(a: &SimulateArgs) -> anyhow::Result<Scenario> {
    let parts = a
        .cycles
        .iter()
        .map(|c| Cycle::named(c))
        .collect::<Result<Vec<_>, _>>()
        .map_err(anyhow::Error::msg)?;
    let mut sc = Scenario::new(Cycle::concat(&parts));
    sc.ambient_c = a.ambient_c;
    sc.start_c = a.start_c;
    sc.hills_m = a.hills;
    sc.elevation_m = a.elevation_m;
    sc.ac = a.ac;
    sc.ac_kw = a.ac_kw;
    sc.wind_kph = a.wind_kph;
    sc.payload_kg = a.payload_kg;
    sc.noise_gps = a.noise_gps;
    sc.disturbance_kw = a.disturbance_kw;
    sc.seed = a.seed;
    for (name, v, lo, hi) in [
        ("--ambient-c", sc.ambient_c, -50.0, 60.0),
        ("--start-c", sc.start_c.unwrap_or(20.0), -50.0, 120.0),
        ("--hills", sc.hills_m, 0.0, 500.0),
        ("--elevation-m", sc.elevation_m, -500.0, 5000.0),
        ("--wind-kph", sc.wind_kph, -100.0, 100.0),
        ("--payload-kg", sc.payload_kg, -300.0, 3000.0),
        ("--noise-gps", sc.noise_gps, 0.0, 5.0),
        ("--disturbance-kw", sc.disturbance_kw, 0.0, 50.0),
        ("--ac-kw", sc.ac_kw.unwrap_or(1.0), 0.0, 15.0),
    ] {
        if !(v.is_finite() && (lo..=hi).contains(&v)) {
            anyhow::bail!("{name} {v}: must lie between {lo} and {hi}");
        }
    }
    Ok(sc)
}

/// Runs `simulate`.
pub fn run(a: &SimulateArgs) -> anyhow::Result<()> {
    let vehicle = resolve::vehicle(a.truth_vehicle.as_deref())?;
    let sc = scenario(a)?;
    let ext = a.out.extension().and_then(|e| e.to_str()).unwrap_or("");
    if ext != "csv" && ext != "log" {
        anyhow::bail!(
            "{}: simulate writes CSV (.csv) or a candump log (.log)",
            a.out.display()
        );
    }
    if a.config.is_some() && ext != "log" {
        anyhow::bail!("--config only applies to a candump log (.log) output");
    }
    let r = simulate(&vehicle, &sc);
    let f = std::fs::File::create(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    let mut w = BufWriter::new(f);
    if ext == "log" {
        crate::sim::candump_out::write_file(&r.records, a.config.as_deref(), &vehicle, &mut w)
            .with_context(|| format!("cannot write {}", a.out.display()))?;
    } else {
        write_csv(&r.records, &mut w)
            .with_context(|| format!("cannot write {}", a.out.display()))?;
    }
    println!(
        "{}: {} on {}, {:.2} km, {:.0} s, truth {:.1} g = {:.2} mpg{}",
        a.out.display(),
        sc.cycle.name,
        vehicle.name,
        r.distance_m / 1000.0,
        sc.cycle.duration_s(),
        r.fuel_true_g,
        r.mpg(&vehicle),
        if r.trace_miss_s > 0.0 {
            format!(", trace missed for {:.1} s (full load)", r.trace_miss_s)
        } else {
            String::new()
        }
    );
    Ok(())
}
