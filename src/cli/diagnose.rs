//! `fueltwin diagnose`: the discrepancy workflow over one or more trips.

use std::path::PathBuf;

use anyhow::Context;

use crate::cli::resolve;
use crate::diagnose::dataset::{Dataset, Trip};
use crate::diagnose::{diagnose_with_progress, html, vehicle_out, Options};
use crate::estimator::{EstimatorConfig, Mode};
use crate::model::Effect;
use crate::replay::load_trace;
use crate::signals::default_stale_after_s;

/// `fueltwin diagnose`.
#[derive(Debug, clap::Args)]
pub struct DiagnoseArgs {
    /// Trips (CSV; several at once).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Vehicle file or name.
    #[arg(long)]
    pub vehicle: Option<String>,
    /// Column map for non-canonical CSV.
    #[arg(long)]
    pub inputs: Option<String>,
    /// Start from all effects off, whatever the vehicle file says (the paper's baseline).
    #[arg(long, conflicts_with = "effects")]
    pub baseline: bool,
    /// Start from exactly these effects (comma-separated names).
    #[arg(long)]
    pub effects: Option<String>,
    /// Write the report as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write the report as an HTML page with SVG plots.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Write the vehicle with what was found switched on and fitted.
    #[arg(long)]
    pub write_vehicle: Option<PathBuf>,
    /// Ambient temperature where none is measured (°C).
    #[arg(long, default_value_t = 20.0)]
    pub ambient_c: f64,
}

/// Runs `diagnose`.
pub fn run(a: &DiagnoseArgs) -> anyhow::Result<()> {
    let input = resolve::vehicle(a.vehicle.as_deref())?;
    let mut vehicle = input.clone();
    if a.baseline {
        vehicle.effects.all_off();
    }
    if let Some(list) = &a.effects {
        let wanted = Effect::parse_list(list).map_err(anyhow::Error::msg)?;
        for e in Effect::ALL {
            vehicle.effects.set_enabled(e, wanted.contains(&e));
        }
    }
    let map = resolve::column_map(a.inputs.as_deref())?;
    let mut trips = Vec::new();
    for f in &a.files {
        let trace = load_trace(f, &map, &vehicle)?;
        for w in &trace.warnings {
            eprintln!("warning: {w}");
        }
        let trip = Trip::from_trace(&trace, default_stale_after_s());
        if !trip.measured_gps.iter().any(|m| m.is_finite()) {
            anyhow::bail!("{}: no measured fuel rate; diagnose compares the model with a measurement (fuel_rate_gps, or map one with --inputs)", f.display());
        }
        trips.push(trip);
    }
    let data = Dataset {
        trips,
        config: EstimatorConfig {
            mode: Mode::Observer,
            default_ambient_c: a.ambient_c,
            start: None,
        },
    };
    // Shown on a terminal only; the workflow knows its number of steps once it starts.
    let mut shown: Option<crate::cli::say::Progress> = None;
    let (report, found) = diagnose_with_progress(&data, &vehicle, &Options::default(), &mut |s| {
        shown
            .get_or_insert_with(|| crate::cli::say::Progress::new("diagnose", s.total as u64))
            .advance(1, s.what)
    });
    drop(shown);
    print!("{}", report.summary());
    if let Some(p) = &a.json {
        std::fs::write(p, serde_json::to_string_pretty(&report)? + "\n")
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    if let Some(p) = &a.report {
        std::fs::write(p, html::page(&report))
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    if let Some(p) = &a.write_vehicle {
        let date = crate::calibrate::report::today_utc();
        let (target, refitted) = vehicle_out::for_writing(&data, &input, &found, &report);
        let start = if a.baseline {
            "all effects off (--baseline)".to_string()
        } else if let Some(e) = &a.effects {
            format!("the effects {e} (--effects)")
        } else {
            "the vehicle file's effects".to_string()
        };
        let files: Vec<String> = a.files.iter().map(|f| f.display().to_string()).collect();
        let spec = a.vehicle.as_deref().unwrap_or(resolve::DEFAULT_VEHICLE);
        let header = vehicle_out::header_lines(spec, &input, &files, &start, &report, refitted);
        let original = resolve::vehicle_text(a.vehicle.as_deref());
        let out = vehicle_out::write(
            original.as_deref(),
            &input,
            &target,
            &report,
            &header,
            &date,
        );
        std::fs::write(p, &out.text).with_context(|| format!("cannot write {}", p.display()))?;
        println!(
            "  wrote {}{} (replay with --vehicle {} to include what was found)",
            p.display(),
            if out.edited {
                ": the input vehicle file with what was found; comments kept"
            } else {
                ": serialised whole, the input file's comments could not be kept"
            },
            p.display()
        );
    }
    Ok(())
}
