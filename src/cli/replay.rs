//! `fueltwin replay`: the estimator over files, a summary on the terminal, the stream and the
//! summary JSON on request.

use std::io::BufWriter;

use anyhow::Context;

use crate::cli::args::ReplayArgs;
use crate::cli::resolve;
use crate::estimator::EstimatorConfig;
use crate::model::thermal::ThermalState;
use crate::replay::{load_trace_with, replay_trace, ReplayOptions, Summary};
use crate::stream::CsvStream;

/// Runs `replay`.
pub fn run(a: &ReplayArgs) -> anyhow::Result<()> {
    if !a.to_can.is_empty() {
        return crate::cli::to_can::run(a);
    }
    if a.speed != 1.0 {
        anyhow::bail!("--speed only applies with --to-can");
    }
    let can = match &a.config {
        Some(p) => Some(crate::daemon::config::Config::load(p)?),
        None => None,
    };
    let mut vehicle = match (&a.vehicle, &can) {
        (None, Some(c)) => c.vehicle.clone(),
        _ => resolve::vehicle(a.vehicle.as_deref())?,
    };
    if a.baseline {
        vehicle.effects.all_off();
    }
    let map = resolve::column_map(a.inputs.as_deref())?;
    let opts = ReplayOptions {
        config: EstimatorConfig {
            mode: a.mode.into(),
            default_ambient_c: a.ambient_c,
            start: a.start_c.map(ThermalState::uniform),
        },
        ..Default::default()
    };
    let mut stream = match &a.out {
        Some(p) => {
            let f = std::fs::File::create(p)
                .with_context(|| format!("cannot create {}", p.display()))?;
            Some(CsvStream::new(BufWriter::new(f))?)
        }
        None => None,
    };
    let mut total = Summary::default();
    let mut io_err = None;
    for file in &a.files {
        let trace = load_trace_with(file, &map, &vehicle, can.as_ref().map(|c| &c.map))?;
        for w in &trace.warnings {
            eprintln!("warning: {w}");
        }
        if trace.warning_count > trace.warnings.len() {
            eprintln!(
                "warning: {}: {} more problems not shown",
                file.display(),
                trace.warning_count - trace.warnings.len()
            );
        }
        let s = replay_trace(&trace, &vehicle, &opts, |r| {
            if let Some(out) = stream.as_mut() {
                if let Err(e) = out.write(r) {
                    io_err.get_or_insert(e);
                }
            }
        });
        if let Some(e) = io_err.take() {
            return Err(e).context("cannot write the estimate stream");
        }
        println!("{}", s.human());
        total.merge(&s);
    }
    if a.files.len() > 1 {
        total.file = format!("all {} files", a.files.len());
        println!("{}", total.human());
    }
    if let Some(out) = stream {
        out.finish().context("cannot flush the estimate stream")?;
    }
    if let Some(p) = &a.summary_json {
        std::fs::write(p, serde_json::to_string_pretty(&total)? + "\n")
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    Ok(())
}
