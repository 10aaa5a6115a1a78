//! `fueltwin demo`: simulates a trip with a hidden effect, replays it with the effect off and
//! then on, and shows the gap before and after. Everything runs in memory from data built into
//! the binary.

use crate::cli::resolve;
use crate::diagnose::dataset::{Dataset, Trip};
use crate::diagnose::{diagnose, Options};
use crate::model::Effect;
use crate::replay::{replay_trace, ReplayOptions, Summary};
use crate::sim::{simulate, to_trace, Cycle, Scenario};

/// `println!` that returns a closed pipe as an error (`fueltwin demo | head` ends quietly)
/// instead of panicking.
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let mut o = std::io::stdout().lock();
        writeln!(o, $($t)*)
            .and_then(|()| o.flush())
            .map_err(|e| crate::cli::io::write_error(std::path::Path::new("-"), e))?;
    }};
}

/// Runs the demo.
pub fn run() -> anyhow::Result<()> {
    let vehicle = resolve::vehicle(None)?;
    let cycle = Cycle::concat(&[
        Cycle::named("udds").map_err(anyhow::Error::msg)?,
        Cycle::named("hwfet").map_err(anyhow::Error::msg)?,
    ]);
    let mut sc = Scenario::new(cycle);
    sc.hills_m = 20.0;
    sc.seed = 7;
    let hidden = Effect::Grade;
    outln!("fueltwin demo: a trip with a hidden effect, replayed without it and with it\n");
    outln!(
        "truth:   {} on {}, {:.0} °C, hot start, rolling hills {:.0} m high every {:.0} km (grade up to {:.1} %),\n         flow-meter noise {:.3} g/s (seed {})",
        vehicle.name,
        sc.cycle.name,
        sc.ambient_c,
        sc.hills_m,
        sc.hill_wavelength_m / 1000.0,
        100.0 * std::f64::consts::PI * sc.hills_m / sc.hill_wavelength_m,
        sc.noise_gps,
        sc.seed
    );
    let r = simulate(&vehicle, &sc);
    outln!(
        "         {:.2} km, {:.0} g of fuel, {:.2} mpg\n",
        r.distance_m / 1000.0,
        r.fuel_true_g,
        r.mpg(&vehicle)
    );
    let trace = to_trace(&r.records, "demo trip", &[]);
    let mut opts = ReplayOptions::default();
    // The same ambient as the truth (and every command's default).
    opts.config.default_ambient_c = crate::cli::ranges::DEFAULT_AMBIENT_C;

    let mut without = vehicle.clone();
    without.effects.set_enabled(hidden, false);
    let mut with = vehicle.clone();
    with.effects.set_enabled(hidden, true);
    let mut grade_g = 0.0;
    let s_off = replay_trace(&trace, &without, &opts, |_| {});
    let s_on = replay_trace(&trace, &with, &opts, |rec| {
        grade_g += rec.estimate.effect_fuel_gps[hidden.index()] * 0.1
    });
    let line = |label: &str, s: &Summary| -> anyhow::Result<()> {
        outln!(
            "{label:<28} predicted {:>7.1} g vs measured {:>7.1} g   fuel error {:>+6.2} %   rate RMSE {:.4} g/s",
            s.fuel_predicted_g,
            s.fuel_measured_g,
            s.fuel_error_pct.unwrap_or(f64::NAN),
            s.rate_rmse_gps.unwrap_or(f64::NAN)
        );
        Ok(())
    };
    line(&format!("replay, `{hidden}` off:"), &s_off)?;
    line(&format!("replay, `{hidden}` on:"), &s_on)?;
    let (a, b) = (
        s_off.rate_rmse_gps.unwrap_or(0.0),
        s_on.rate_rmse_gps.unwrap_or(0.0),
    );
    outln!(
        "\nthe gap: rate RMSE {a:.4} -> {b:.4} g/s ({:.0} % smaller; the flow-meter noise floor is {:.3} g/s);",
        100.0 * (1.0 - b / a.max(1e-12)),
        sc.noise_gps
    );
    outln!(
        "         `{hidden}` accounts for {grade_g:+.1} g over the trip in the model's attribution (climbs cost, descents refund)."
    );

    // Now without being told: the diagnosis searches the effect library itself.
    outln!("\nfueltwin diagnose, starting from the model without `{hidden}`:\n");
    let data = Dataset {
        trips: vec![Trip::from_trace(&trace, opts.stale_after_s)],
        config: opts.config,
    };
    let (report, found) = diagnose(&data, &without, &Options::default());
    outln!("{}", report.summary().trim_end_matches('\n'));
    let named = report.added.first().map(|a| a.effect.as_str());
    let s_found = replay_trace(&trace, &found, &opts, |_| {});
    line("replay with what it found:", &s_found)?;
    match named {
        Some(n) if n == hidden.name() => {
            outln!("\nit named the hidden effect, `{n}`, and the gap closed to the noise floor.")
        }
        Some(n) => outln!("\nit named `{n}`, not the hidden `{hidden}`: see the report above."),
        None => outln!("\nit named nothing: see the report above."),
    }
    outln!("\nnext: `fueltwin simulate --cycle udds --hills 20 --out trip.csv`, then `fueltwin diagnose trip.csv --baseline --report report.html`.");
    Ok(())
}
