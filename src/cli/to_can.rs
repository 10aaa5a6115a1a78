//! `fueltwin replay FILE.log --to-can IFACE [--speed X]`: plays a candump log onto CAN
//! interfaces with the log's own timing, as can-utils' `canplayer` does.
//!
//! Interfaces: `--to-can vcan0` sends every frame to vcan0; `--to-can vcan0=can0 --to-can
//! vcan1=can1` sends what the log saw on can0 to vcan0 and so on (canplayer's `IFACE=LOGIFACE`);
//! a plain IFACE next to pairs takes the frames of the interfaces no pair names. Frames are
//! sent at (log time − first log time) / speed after the start; when the bus or the machine
//! falls behind, frames go out as fast as they can and the schedule is not shifted.

use std::collections::BTreeMap;
use std::io::BufReader;
use std::time::{Duration, Instant};

use anyhow::Context;

use crate::can::CandumpReader;
use crate::cli::args::ReplayArgs;
use crate::daemon::bus::to_socketcan;

/// Where the frames of each log interface go.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Targets {
    /// Log interface → target interface.
    pub pairs: BTreeMap<String, String>,
    /// Target of every other log interface.
    pub rest: Option<String>,
}

fn check_iface(name: &str) -> anyhow::Result<()> {
    if name.is_empty()
        || name.len() > 15
        || !name.bytes().all(|b| b.is_ascii_graphic() && b != b'/')
    {
        return Err(crate::cli::exit::usage(format!(
            "--to-can: `{name}` is not an interface name (1 to 15 printable characters)"
        )));
    }
    Ok(())
}

impl Targets {
    /// Parses `IFACE` and `IFACE=LOGIFACE` arguments.
    pub fn parse(specs: &[String]) -> anyhow::Result<Targets> {
        let mut t = Targets::default();
        for s in specs {
            match s.split_once('=') {
                Some((to, from)) => {
                    check_iface(to)?;
                    check_iface(from)?;
                    if t.pairs.insert(from.to_string(), to.to_string()).is_some() {
                        return Err(crate::cli::exit::usage(format!(
                            "--to-can: log interface {from} is mapped twice"
                        )));
                    }
                }
                None => {
                    check_iface(s)?;
                    if t.rest.replace(s.clone()).is_some() {
                        return Err(crate::cli::exit::usage(
                            "--to-can: give at most one interface without `=LOGIFACE`",
                        ));
                    }
                }
            }
        }
        Ok(t)
    }

    /// The target of log interface `log_iface`.
    pub fn target(&self, log_iface: &str) -> Option<&str> {
        self.pairs
            .get(log_iface)
            .map(String::as_str)
            .or(self.rest.as_deref())
    }
}

/// When (after the start) a frame logged at `ts_us` goes out, for a log starting at `t0_us`.
pub fn due(ts_us: u64, t0_us: u64, speed: f64) -> Duration {
    Duration::from_secs_f64(ts_us.saturating_sub(t0_us) as f64 / 1e6 / speed)
}

/// Runs `replay --to-can`.
pub fn run(a: &ReplayArgs) -> anyhow::Result<()> {
    let [file] = a.files.as_slice() else {
        return Err(crate::cli::exit::usage(format!(
            "--to-can plays one candump log; {} files given",
            a.files.len()
        )));
    };
    if !(a.speed.is_finite() && a.speed > 0.0 && a.speed <= 1000.0) {
        return Err(crate::cli::exit::usage(format!(
            "--speed {}: must be above 0 and at most 1000",
            a.speed
        )));
    }
    if a.out.is_some() || a.summary_json.is_some() {
        return Err(crate::cli::exit::usage(
            "--to-can plays the log; --out and --summary-json do not apply",
        ));
    }
    let targets = Targets::parse(&a.to_can)?;
    // `-` plays standard input (`candump -L can0 | … | fueltwin replay - --to-can vcan0`).
    let mut reader = CandumpReader::new(BufReader::with_capacity(
        1 << 16,
        crate::cli::io::open_input(file)?,
    ));
    let mut sockets: BTreeMap<String, socketcan::CanFdSocket> = BTreeMap::new();
    let start = Instant::now();
    let mut t0 = None;
    let (mut sent, mut skipped, mut bad) = (0u64, 0u64, 0u64);
    while let Some(rec) = reader.read_record() {
        let rec = match rec {
            Ok(r) => r,
            Err(e) => {
                bad += 1;
                if bad <= 10 {
                    crate::cli::say::warn(format!("{}: {e}", crate::cli::io::name(file, true)));
                }
                continue;
            }
        };
        let iface = reader
            .interface_name(rec.interface)
            .unwrap_or("")
            .to_string();
        let Some(target) = targets.target(&iface) else {
            skipped += 1;
            continue;
        };
        let t0 = *t0.get_or_insert(rec.timestamp_us);
        let at = due(rec.timestamp_us, t0, a.speed);
        if let Some(wait) = at.checked_sub(start.elapsed()) {
            std::thread::sleep(wait);
        }
        if !sockets.contains_key(target) {
            let s = <socketcan::CanFdSocket as socketcan::Socket>::open(target)
                .with_context(|| format!("cannot open CAN interface {target}"))?;
            sockets.insert(target.to_string(), s);
        }
        let sock = &sockets[target];
        let Some(frame) = to_socketcan(&rec.frame) else {
            skipped += 1;
            continue;
        };
        send(sock, &frame).with_context(|| {
            format!(
                "{} line {}: cannot send to {target}",
                file.display(),
                reader.line_number()
            )
        })?;
        sent += 1;
    }
    println!(
        "{}: {sent} frames played in {:.1} s onto {}{}{}",
        file.display(),
        start.elapsed().as_secs_f64(),
        sockets.keys().cloned().collect::<Vec<_>>().join(", "),
        if skipped > 0 {
            format!("; {skipped} frames skipped (interfaces not mapped)")
        } else {
            String::new()
        },
        if bad > 0 {
            format!("; {bad} bad lines")
        } else {
            String::new()
        }
    );
    Ok(())
}

/// Writes one frame, waiting while the transmit queue is full (ENOBUFS) as canplayer does.
fn send(sock: &socketcan::CanFdSocket, frame: &socketcan::CanAnyFrame) -> std::io::Result<()> {
    use socketcan::Socket;
    let mut tries = 0;
    loop {
        match sock.write_frame(frame) {
            Ok(()) => return Ok(()),
            Err(e) if e.raw_os_error() == Some(libc::ENOBUFS) && tries < 2000 => {
                tries += 1;
                std::thread::sleep(Duration::from_micros(500));
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_like_canplayer() {
        let t = Targets::parse(&["vcan0".into()]).unwrap();
        assert_eq!(t.target("can0"), Some("vcan0"));
        assert_eq!(t.target("can1"), Some("vcan0"));
        let t = Targets::parse(&["vcan0=can0".into(), "vcan1=can1".into()]).unwrap();
        assert_eq!(t.target("can1"), Some("vcan1"));
        assert_eq!(t.target("can2"), None);
        assert!(Targets::parse(&["a".into(), "b".into()]).is_err());
        assert!(Targets::parse(&["vcan0=can0".into(), "vcan1=can0".into()]).is_err());
        assert!(Targets::parse(&["averyveryverylongname".into()]).is_err());
    }

    #[test]
    fn schedule_follows_the_log_clock() {
        assert_eq!(
            due(1_000_500_000, 1_000_000_000, 1.0),
            Duration::from_millis(500)
        );
        assert_eq!(
            due(1_000_500_000, 1_000_000_000, 2.0),
            Duration::from_millis(250)
        );
        assert_eq!(due(999, 1000, 1.0), Duration::ZERO);
    }
}
