//! Frames from a candump log instead of SocketCAN, on the log's own timing (optionally faster,
//! optionally looped): the daemon on a desk, without CAN hardware or vcan. `fueltwin run
//! --from-log` uses it to try a configuration against a recorded drive and to test the daemon
//! as a process (the kill test) on machines whose kernel has no CAN.
//!
//! A plain thread reads the log (streaming, line by line) and sleeps until each frame is due,
//! then hands it to the bus task of the frame's interface through the same bounded channel
//! the tests use ([`FrameSource::Channel`]); a full channel blocks the reader, never the
//! daemon. Frames of interfaces the configuration does not name are skipped.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use tokio::sync::mpsc;

use crate::can::candump::CandumpReader;
use crate::daemon::bus::{BusEvent, FrameSource};
use crate::signals::can_map::CanMap;

/// Frames queued per bus between the log reader and the bus task.
const QUEUE: usize = 4096;

/// How to play the log.
#[derive(Debug, Clone)]
pub struct LogPlay {
    /// The candump log.
    pub path: PathBuf,
    /// Speed factor (1 = the log's timing).
    pub speed: f64,
    /// Start again at the end, for as long as the daemon runs.
    pub repeat: bool,
}

/// Opens the log and starts the reader thread; one frame source per bus of `map`.
pub fn start(play: &LogPlay, map: &CanMap) -> anyhow::Result<Vec<FrameSource>> {
    if !(play.speed.is_finite() && play.speed > 0.0 && play.speed <= 1000.0) {
        anyhow::bail!("--speed {}: must be above 0 and at most 1000", play.speed);
    }
    // Fail now, naming the file, rather than in the thread.
    std::fs::File::open(&play.path)
        .map_err(|e| anyhow::anyhow!("--from-log {}: {e}", play.path.display()))?;
    let mut txs = Vec::new();
    let mut sources = Vec::new();
    for _ in &map.buses {
        let (tx, rx) = mpsc::channel(QUEUE);
        txs.push(tx);
        sources.push(FrameSource::Channel(rx));
    }
    let buses: Vec<(String, String)> = map
        .buses
        .iter()
        .map(|b| (b.interface.clone(), b.name.clone()))
        .collect();
    let play = play.clone();
    std::thread::Builder::new()
        .name("fueltwin-log".into())
        .spawn(move || feed(&play, &buses, &txs))?;
    Ok(sources)
}

/// The reader thread: plays the log (again and again with `repeat`) until a bus task is gone.
fn feed(play: &LogPlay, buses: &[(String, String)], txs: &[mpsc::Sender<BusEvent>]) {
    let t0 = Instant::now();
    // Log time already played in earlier rounds (µs of log time).
    let mut offset_us = 0u64;
    loop {
        match play_once(&play.path, play.speed, buses, txs, t0, offset_us) {
            Ok(Some(end_us)) => offset_us = end_us,
            Ok(None) => return,
            Err(e) => {
                tracing::error!("{e}");
                return;
            }
        }
        if !play.repeat {
            tracing::info!(log = %play.path.display(), "end of the log");
            return;
        }
    }
}

/// One pass over the log; the log time reached (µs), or `None` when the daemon is gone.
fn play_once(
    path: &Path,
    speed: f64,
    buses: &[(String, String)],
    txs: &[mpsc::Sender<BusEvent>],
    t0: Instant,
    offset_us: u64,
) -> anyhow::Result<Option<u64>> {
    let f = std::fs::File::open(path)
        .map_err(|e| anyhow::anyhow!("--from-log {}: {e}", path.display()))?;
    let mut rd = CandumpReader::new(std::io::BufReader::new(f));
    let mut first: Option<u64> = None;
    let mut last_us = offset_us;
    let mut iface_bus: Vec<Option<usize>> = Vec::new();
    let mut bad = 0u64;
    while let Some(rec) = rd.read_record() {
        let rec = match rec {
            Ok(r) => r,
            Err(e) => {
                bad += 1;
                if bad <= 5 {
                    tracing::warn!("{}: {e}", path.display());
                }
                continue;
            }
        };
        let ii = usize::from(rec.interface.0);
        if iface_bus.len() <= ii {
            let name = rd.interface_name(rec.interface).unwrap_or("");
            let b = buses.iter().position(|(i, n)| i == name || n == name);
            iface_bus.resize(ii + 1, None);
            iface_bus[ii] = b;
        }
        let Some(bus) = iface_bus[ii] else { continue };
        let first = *first.get_or_insert(rec.timestamp_us);
        // A log whose clock goes backwards plays those frames at once.
        let log_us = offset_us + rec.timestamp_us.saturating_sub(first);
        last_us = last_us.max(log_us);
        let due = t0 + Duration::from_secs_f64(last_us as f64 / 1e6 / speed);
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
        if txs[bus].blocking_send(BusEvent::Frame(rec.frame)).is_err() {
            return Ok(None);
        }
    }
    // The next round starts one nominal frame gap later.
    Ok(Some(last_us + 10_000))
}
