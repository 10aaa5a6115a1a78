//! What the daemon tests share: a simulated trip as a candump log on can0/can1 (the shipped
//! map), and the shipped configuration with other interfaces and outputs.

use fueltwin::cli::resolve;
use fueltwin::daemon::config::{Config, BUILTIN_CONFIG};
use fueltwin::sim::candump_out::{write_candump, CandumpOptions};
use fueltwin::sim::{simulate, Cycle, Scenario};

/// A simulated trip of `seconds` (UDDS from 20 s on, where the car moves, warm start at 20 °C)
/// as a candump log on can0 and can1, the clock starting at 0.
pub fn trip_candump(seconds: usize) -> Vec<u8> {
    let v = resolve::vehicle(None).unwrap();
    let mut sc = Scenario::new(Cycle::named("udds").unwrap());
    sc.start_c = Some(20.0);
    let r = simulate(&v, &sc);
    let recs: Vec<_> = r.records[200..200 + seconds * 10 + 1]
        .iter()
        .map(|x| {
            let mut y = *x;
            y.time_s -= 20.0;
            y
        })
        .collect();
    let cfg = Config::builtin(Some(&v)).unwrap();
    let mut log = Vec::new();
    write_candump(
        &recs,
        &cfg.map,
        &v.fuel,
        &CandumpOptions::default(),
        &mut log,
    )
    .unwrap();
    log
}

/// The shipped configuration with the vehicle and instrumentation buses on `interfaces`, a
/// `[publish]` table of `publish` lines and a `[daemon]` table of `daemon` lines.
pub fn config_text(interfaces: (&str, &str), publish: &str, daemon: &str) -> String {
    let head = BUILTIN_CONFIG
        .split("# --- outputs")
        .next()
        .unwrap()
        .replace(
            "interface = \"can0\"",
            &format!("interface = \"{}\"", interfaces.0),
        )
        .replace(
            "interface = \"can1\"",
            &format!("interface = \"{}\"", interfaces.1),
        );
    format!("{head}\n[publish]\n{publish}\n[daemon]\n{daemon}\n")
}
