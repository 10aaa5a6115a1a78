//! The `fueltwin` binary: parses the command line and hands it to the library. Failures print
//! their chain and exit with the status of their kind (`cli::exit`); a write to a closed pipe
//! (`fueltwin decode … | head -1`) ends quietly with status 0.

fn main() {
    let cli = fueltwin::cli::parse();
    if let Err(e) = fueltwin::cli::run(cli) {
        if fueltwin::cli::exit::is_broken_pipe(&e) {
            std::process::exit(0);
        }
        eprintln!("error: {e}");
        for cause in e.chain().skip(1) {
            eprintln!("  caused by: {cause}");
        }
        std::process::exit(fueltwin::cli::exit::code_of(&e));
    }
}
