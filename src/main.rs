//! The `fueltwin` binary: parses the command line and hands it to the library.

use clap::Parser;

fn main() {
    let cli = fueltwin::cli::Cli::parse();
    if let Err(e) = fueltwin::cli::run(cli) {
        eprintln!("error: {e}");
        for cause in e.chain().skip(1) {
            eprintln!("  caused by: {cause}");
        }
        std::process::exit(2);
    }
}
