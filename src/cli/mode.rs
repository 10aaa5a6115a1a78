//! The `--mode` option that replay and calibrate share, in its own file so that the argument
//! definitions and the commands both import it without importing each other.

use clap::ValueEnum;

use crate::estimator::Mode;

/// How measured temperatures, gear and engine speed are used.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum ModeArg {
    /// Fresh measurements replace the modelled state.
    Observer,
    /// The model keeps its own state and only compares.
    Simulation,
}

impl From<ModeArg> for Mode {
    /// The estimator's mode of the command-line choice.
    fn from(m: ModeArg) -> Mode {
        match m {
            ModeArg::Observer => Mode::Observer,
            ModeArg::Simulation => Mode::Simulation,
        }
    }
}
