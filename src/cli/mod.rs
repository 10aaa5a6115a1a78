//! The command line: argument definitions and one file per command. `main.rs` only calls
//! [`run`].

pub mod args;
pub mod calibrate;
pub mod check_config;
pub mod decode;
pub mod demo;
pub mod diagnose;
pub mod exit;
pub mod io;
pub mod mode;
pub mod replay;
pub mod resolve;
pub mod run;
pub mod say;
pub mod simulate;
pub mod to_can;
pub mod watch;

pub use args::{Cli, Command};

/// Runs the parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Replay(a) => replay::run(&a),
        Command::Simulate(a) => simulate::run(&a),
        Command::Diagnose(a) => diagnose::run(&a),
        Command::Decode(a) => decode::run(&a),
        Command::Watch(a) => watch::run(&a),
        Command::Calibrate(a) => calibrate::run(&a),
        Command::Run(a) => run::run(&a),
        Command::CheckConfig(a) => check_config::run(&a),
        Command::Demo => demo::run(),
    }
}
