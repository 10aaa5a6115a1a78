//! `fueltwin run`: the daemon. Reads the configuration, sets up logging (`FUELTWIN_LOG` or
//! `RUST_LOG`, default `info`; plain lines without time stamps under systemd, whose journal
//! stamps them), and runs [`crate::daemon::run`] on a single-threaded tokio runtime until
//! SIGTERM or SIGINT.

use std::path::PathBuf;

use crate::daemon::{self, notify::Notifier, shutdown, Config, RunOptions};

/// `fueltwin run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Configuration file; default config/fueltwin.toml, else /etc/fueltwin/fueltwin.toml.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Check the configuration (TOML keys, DBC files, every bus, message and signal, the
    /// vehicle) and exit.
    #[arg(long)]
    pub check: bool,
}

/// The configuration file `run` uses.
pub fn config_path(given: Option<&std::path::Path>) -> PathBuf {
    if let Some(p) = given {
        return p.to_path_buf();
    }
    let local = PathBuf::from("config/fueltwin.toml");
    if local.exists() {
        return local;
    }
    PathBuf::from("/etc/fueltwin/fueltwin.toml")
}

/// Sets up `tracing` once (later calls do nothing).
pub fn init_logging() {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_env("FUELTWIN_LOG")
        .or_else(|_| EnvFilter::try_from_default_env())
        .unwrap_or_else(|_| EnvFilter::new("info"));
    let journal = std::env::var_os("JOURNAL_STREAM").is_some();
    let b = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false);
    let _ = if journal {
        b.without_time().with_ansi(false).try_init()
    } else {
        b.try_init()
    };
}

/// Runs `run`.
pub fn run(a: &RunArgs) -> anyhow::Result<()> {
    let path = config_path(a.config.as_deref());
    let cfg = Config::load(&path)?;
    if a.check {
        println!("{}: OK", cfg.origin);
        println!("  vehicle   {}", cfg.vehicle.name);
        for b in &cfg.map.buses {
            println!(
                "  bus       {} on {} ({:?}), {} ({} messages)",
                b.name,
                b.interface,
                b.role,
                b.dbc.source(),
                b.dbc.messages().len()
            );
        }
        for c in crate::signals::Channel::ALL {
            let s = &cfg.map.sources[c.index()];
            if !s.is_empty() {
                println!(
                    "  input     {:<17} stale after {:>4} s: {}",
                    c.column(),
                    cfg.map.stale_after_s[c.index()],
                    s.join(" > ")
                );
            }
        }
        if let Some(s) = &cfg.socket {
            println!("  socket    {}", s.path.display());
        }
        if let Some(c) = &cfg.csv {
            println!("  csv       {c}");
        }
        match &cfg.can {
            Some(c) => println!("  can out   {} ({})", c.interface, c.dbc.source()),
            None => println!("  can out   off"),
        }
        return Ok(());
    }
    init_logging();
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    rt.block_on(async {
        let opts = RunOptions {
            notifier: Notifier::from_env(),
            ..Default::default()
        };
        let report = daemon::run(cfg, opts, async {
            let s = shutdown::signal().await;
            tracing::info!("{s}: shutting down");
        })
        .await?;
        if let Some(p) = &report.csv {
            tracing::info!(steps = report.steps, csv = %p.display(), "done");
        }
        Ok(())
    })
}
