//! `fueltwin run` on real SocketCAN (vcan0, vcan1; natively or in the throwaway VM of
//! `tests/vcan/`): a simulated candump log played onto the buses with can-utils' `canplayer`
//! and with `fueltwin replay --to-can`, the Unix socket read and compared with an offline replay
//! of the same log; interfaces taken down and up, deleted and made again; malformed, unknown and
//! error frames sent; the daemon keeps going and counts them.

mod vcan_common;

use std::io::{BufRead, BufReader, Read};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use fueltwin::can::frame::CanFrame;
use fueltwin::can::CandumpReader;
use fueltwin::cli::resolve;
use fueltwin::daemon::bus::to_socketcan;
use fueltwin::daemon::config::{Config, BUILTIN_CONFIG};
use fueltwin::replay::{load_trace, replay_trace, ReplayOptions};
use fueltwin::signals::ColumnMap;
use fueltwin::sim::candump_out::{write_candump, CandumpOptions};
use fueltwin::sim::{simulate, Cycle, Scenario};
use serde_json::Value;
use socketcan::Socket;

const BIN: &str = env!("CARGO_BIN_EXE_fueltwin");

/// A simulated trip of `seconds` (UDDS from 20 s on) as a candump log on can0/can1.
fn write_trip(path: &Path, seconds: usize) {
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
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    write_candump(&recs, &cfg.map, &v.fuel, &CandumpOptions::default(), &mut f).unwrap();
}

/// Where the socket goes: a Unix socket cannot be bound on the VM's 9p work dir, so /tmp.
fn socket_path(dir: &Path) -> PathBuf {
    let name = dir.file_name().and_then(|n| n.to_str()).unwrap_or("x");
    let d = std::env::temp_dir().join(format!("ft-vcan-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join("est.sock")
}

/// The shipped configuration on vcan0/vcan1 with outputs in `dir` (the socket in /tmp).
fn write_config(dir: &Path) -> PathBuf {
    let head = BUILTIN_CONFIG
        .split("# --- outputs")
        .next()
        .unwrap()
        .replace("interface = \"can0\"", "interface = \"vcan0\"")
        .replace("interface = \"can1\"", "interface = \"vcan1\"");
    let text = format!(
        "{head}\n[publish]\nsocket = \"{}\"\ncsv = \"{}\"\n[daemon]\nreconnect_min_ms = 50\nreconnect_max_ms = 500\nhealth_log_s = 0\n",
        socket_path(dir).display(),
        dir.join("est.csv").display()
    );
    let p = dir.join("vcan.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// The daemon as a child process, its socket read on a thread.
struct Daemon {
    child: Child,
    lines: Arc<Mutex<Vec<Value>>>,
    stop: Arc<AtomicBool>,
    reader: Option<std::thread::JoinHandle<()>>,
    log: PathBuf,
}

impl Daemon {
    fn start(dir: &Path) -> Daemon {
        let cfg = write_config(dir);
        let log = dir.join("daemon.log");
        let child = Command::new(BIN)
            .args(["run", "--allow-root", "--config"])
            .arg(&cfg)
            .env("FUELTWIN_LOG", "info")
            .stderr(std::fs::File::create(&log).unwrap())
            .stdout(Stdio::null())
            .spawn()
            .unwrap();
        let sock = socket_path(dir);
        let mut stream = None;
        let mut last_err = String::new();
        vcan_common::wait_until(Duration::from_secs(20), || {
            match UnixStream::connect(&sock) {
                Ok(s) => {
                    stream = Some(s);
                    true
                }
                Err(e) => {
                    last_err = e.to_string();
                    false
                }
            }
        });
        let stream = stream.unwrap_or_else(|| {
            panic!(
                "cannot connect to {} ({last_err}); log:\n{}",
                sock.display(),
                std::fs::read_to_string(&log).unwrap_or_default()
            )
        });
        stream
            .set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
        let lines = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let (l, s) = (Arc::clone(&lines), Arc::clone(&stop));
        let reader = std::thread::spawn(move || {
            let mut r = BufReader::new(stream);
            let mut buf = String::new();
            while !s.load(Ordering::Relaxed) {
                match r.read_line(&mut buf) {
                    Ok(0) => break,
                    Ok(_) => {
                        if buf.ends_with('\n') {
                            l.lock()
                                .unwrap()
                                .push(serde_json::from_str(&buf).expect("JSON line"));
                            buf.clear();
                        }
                    }
                    Err(_) => {} // timeout: look at the stop flag
                }
            }
        });
        Daemon {
            child,
            lines,
            stop,
            reader: Some(reader),
            log,
        }
    }

    fn last(&self) -> Option<Value> {
        self.lines.lock().unwrap().last().cloned()
    }

    fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// SIGTERM; the daemon must exit 0 within 10 s.
    fn stop(mut self) -> (Vec<Value>, String) {
        // SAFETY: a signal to our own child.
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
        let t = Instant::now();
        let status = loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                break s;
            }
            assert!(
                t.elapsed() < Duration::from_secs(10),
                "no exit after SIGTERM"
            );
            std::thread::sleep(Duration::from_millis(20));
        };
        self.stop.store(true, Ordering::Relaxed);
        if let Some(r) = self.reader.take() {
            let _ = r.join();
        }
        let log = self.log_text();
        assert!(status.success(), "{status:?}\n{log}");
        let lines = std::mem::take(&mut *self.lines.lock().unwrap());
        (lines, log)
    }
}

/// Contiguous runs of steps with vehicle speed (state running or degraded).
fn segments(lines: &[Value]) -> Vec<Vec<Value>> {
    let mut out: Vec<Vec<Value>> = Vec::new();
    let mut cur = Vec::new();
    for l in lines {
        let s = l["state"].as_str().unwrap_or("");
        if s == "running" || s == "degraded" {
            cur.push(l.clone());
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

fn delta(seg: &[Value], key: &str) -> f64 {
    seg.last().unwrap()[key].as_f64().unwrap() - seg[0][key].as_f64().unwrap()
}

#[test]
fn daemon_matches_offline_replay_with_canplayer_and_to_can() {
    std::env::set_var("FUELTWIN_VM_TIMEOUT", "300");
    let Some(env) = vcan_common::in_vcan_env_or_reexec(
        "daemon_matches_offline_replay_with_canplayer_and_to_can",
    ) else {
        return;
    };
    let dir = env.work_path("e2e");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let trip = dir.join("trip.log");
    let secs = 15;
    write_trip(&trip, secs);

    // Offline: the same log through the built-in map.
    let v = resolve::vehicle(None).unwrap();
    let trace = load_trace(&trip, &ColumnMap::canonical(), &v).unwrap();
    let off = replay_trace(&trace, &v, &ReplayOptions::default(), |_| {});

    let d = Daemon::start(&dir);
    std::thread::sleep(Duration::from_millis(500));
    let t = Instant::now();
    let st = Command::new("canplayer")
        .arg("-I")
        .arg(&trip)
        .args(["vcan0=can0", "vcan1=can1"])
        .status();
    let canplayer_ran = matches!(st, Ok(s) if s.success());
    println!("canplayer: {st:?} in {:.1} s", t.elapsed().as_secs_f64());
    std::thread::sleep(Duration::from_secs(2));
    let t = Instant::now();
    let out = Command::new(BIN)
        .arg("replay")
        .arg(&trip)
        .args(["--to-can", "vcan0=can0", "--to-can", "vcan1=can1"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "replay --to-can: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    println!(
        "replay --to-can: {} in {:.1} s",
        String::from_utf8_lossy(&out.stdout).trim(),
        t.elapsed().as_secs_f64()
    );
    std::thread::sleep(Duration::from_secs(2));
    let (lines, log) = d.stop();
    let segs = segments(&lines);
    let want = if canplayer_ran { 2 } else { 1 };
    assert_eq!(segs.len(), want, "playbacks seen: {}\n{log}", segs.len());
    for (k, seg) in segs.iter().enumerate() {
        let pred = delta(seg, "fuel_predicted_g");
        let meas = delta(seg, "fuel_measured_g");
        let dp = 100.0 * (pred - off.fuel_predicted_g).abs() / off.fuel_predicted_g;
        let dm = 100.0 * (meas - off.fuel_measured_g).abs() / off.fuel_measured_g;
        println!(
            "playback {k}: {} steps live vs {} offline; predicted {pred:.2} g vs {:.2} g ({dp:.2} %), measured {meas:.2} g vs {:.2} g ({dm:.2} %)",
            seg.len(),
            off.steps,
            off.fuel_predicted_g,
            off.fuel_measured_g
        );
        assert!(
            (seg.len() as i64 - off.steps as i64).abs() <= 15,
            "steps {} vs {}",
            seg.len(),
            off.steps
        );
        assert!(
            dp < 8.0,
            "predicted fuel {pred} g live, {} g offline",
            off.fuel_predicted_g
        );
        assert!(
            dm < 8.0,
            "measured fuel {meas} g live, {} g offline",
            off.fuel_measured_g
        );
        let mid = &seg[seg.len() / 2];
        assert!(mid["coolant_measured_c"].as_f64().is_some(), "{mid}");
        assert!(mid["fuel_measured_gps"].as_f64().is_some(), "{mid}");
    }
    let last = lines.last().unwrap();
    let h = &last["health"]["buses"];
    assert_eq!(h["vehicle"]["unknown_ids"], 0, "{h}");
    assert_eq!(h["vehicle"]["decode_errors"], 0, "{h}");
    assert!(h["vehicle"]["frames"].as_u64().unwrap() > 1000, "{h}");
    let csv = std::fs::read_to_string(dir.join("est.csv")).unwrap();
    assert!(csv.lines().count() > 100 && csv.ends_with('\n'));
}

/// Plays frames in a loop onto both buses until stopped; reopens a socket whose interface
/// went away, ignores write errors while an interface is down.
fn feeder(
    frames: Vec<(u64, usize, CanFrame)>,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let open = |i: usize| socketcan::CanFdSocket::open(vcan_common::IFACES[i]).ok();
        let mut socks = [open(0), open(1)];
        let span = frames.last().map_or(1, |f| f.0 + 10_000);
        let start = Instant::now();
        let mut lap = 0u64;
        while !stop.load(Ordering::Relaxed) {
            for (t, bus, f) in &frames {
                if stop.load(Ordering::Relaxed) {
                    return;
                }
                let due = Duration::from_micros(lap * span + t);
                if let Some(w) = due.checked_sub(start.elapsed()) {
                    std::thread::sleep(w);
                }
                let Some(sf) = to_socketcan(f) else { continue };
                let ok = socks[*bus]
                    .as_ref()
                    .is_some_and(|s| s.write_frame(&sf).is_ok());
                if !ok {
                    socks[*bus] = open(*bus);
                }
            }
            lap += 1;
        }
    })
}

fn frames_of(log: &Path) -> Vec<(u64, usize, CanFrame)> {
    let mut rd = CandumpReader::new(BufReader::new(std::fs::File::open(log).unwrap()));
    let mut out = Vec::new();
    let mut t0 = None;
    while let Some(Ok(r)) = rd.read_record() {
        let t0 = *t0.get_or_insert(r.timestamp_us);
        let bus = usize::from(rd.interface_name(r.interface) != Some("can0"));
        out.push((r.timestamp_us - t0, bus, r.frame));
    }
    out
}

fn bus_health(d: &Daemon, bus: &str, key: &str) -> u64 {
    d.last()
        .and_then(|l| l["health"]["buses"][bus][key].as_u64())
        .unwrap_or(0)
}

#[test]
fn daemon_recovers_from_interfaces_going_away_and_counts_bad_frames() {
    std::env::set_var("FUELTWIN_VM_TIMEOUT", "300");
    let Some(env) = vcan_common::in_vcan_env_or_reexec(
        "daemon_recovers_from_interfaces_going_away_and_counts_bad_frames",
    ) else {
        return;
    };
    let dir = env.work_path("recover");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let trip = dir.join("trip.log");
    write_trip(&trip, 10);
    let d = Daemon::start(&dir);
    let stop = Arc::new(AtomicBool::new(false));
    let feed = feeder(frames_of(&trip), Arc::clone(&stop));
    let running = |d: &Daemon| d.last().is_some_and(|l| l["state"] == "running");
    assert!(
        vcan_common::wait_until(Duration::from_secs(10), || running(&d)),
        "{}",
        d.log_text()
    );

    // vcan0 down for a second, then up: ENETDOWN, reopened, running again.
    env.link_down("vcan0");
    std::thread::sleep(Duration::from_secs(1));
    env.link_up("vcan0");
    assert!(
        vcan_common::wait_until(Duration::from_secs(10), || bus_health(
            &d,
            "vehicle",
            "reconnects"
        ) >= 1),
        "no reconnect of vcan0:\n{}",
        d.log_text()
    );
    let f0 = bus_health(&d, "vehicle", "frames");
    assert!(vcan_common::wait_until(
        Duration::from_secs(10),
        || bus_health(&d, "vehicle", "frames") > f0 + 100
    ));
    assert!(
        vcan_common::wait_until(Duration::from_secs(10), || running(&d)),
        "{}",
        d.log_text()
    );
    assert!(bus_health(&d, "vehicle", "read_errors") >= 1);

    // vcan1 deleted and made again: ENODEV, retried with back-off, reopened.
    env.delete("vcan1");
    std::thread::sleep(Duration::from_secs(1));
    env.create("vcan1");
    env.set_mtu("vcan1", vcan_common::CANFD_MTU);
    env.link_up("vcan1");
    assert!(
        vcan_common::wait_until(Duration::from_secs(15), || bus_health(
            &d,
            "instrumentation",
            "reconnects"
        ) >= 1),
        "no reconnect of vcan1:\n{}",
        d.log_text()
    );
    assert!(
        vcan_common::wait_until(Duration::from_secs(10), || d.last().is_some_and(|l| l
            ["fuel_measured_gps"]
            .as_f64()
            .is_some()
            && l["state"] == "running")),
        "flow meter back:\n{}",
        d.log_text()
    );

    // A short frame of a known message, an unknown identifier, an error frame.
    let tx = vcan_common::open_can_fd("vcan0");
    let short = CanFrame::new_classic(0x201, false, &[0x12]).unwrap();
    let unknown = CanFrame::new_classic(0x7E8, false, &[0; 8]).unwrap();
    for f in [short, unknown] {
        tx.write_frame(&to_socketcan(&f).unwrap()).unwrap();
    }
    let err = CanFrame::new_error(0x40, &[0; 8]).unwrap();
    let err_sent = tx.write_frame(&to_socketcan(&err).unwrap());
    println!("error frame written to vcan0: {err_sent:?}");
    assert!(vcan_common::wait_until(Duration::from_secs(5), || {
        bus_health(&d, "vehicle", "decode_errors") >= 1
            && bus_health(&d, "vehicle", "unknown_ids") >= 1
    }));
    if err_sent.is_ok() {
        assert!(
            vcan_common::wait_until(Duration::from_secs(5), || bus_health(
                &d,
                "vehicle",
                "error_frames"
            ) >= 1),
            "error frame not counted"
        );
        assert!(bus_health(&d, "vehicle", "bus_off") >= 1);
    }
    // And it keeps going.
    let steps0 = d.last().unwrap()["health"]["steps"].as_u64().unwrap();
    assert!(vcan_common::wait_until(Duration::from_secs(5), || {
        d.last().is_some_and(|l| {
            l["health"]["steps"].as_u64().unwrap() > steps0 + 10 && l["state"] == "running"
        })
    }));
    stop.store(true, Ordering::Relaxed);
    let _ = feed.join();
    let (_lines, log) = d.stop();
    assert!(
        log.contains("read failed; reopening") || log.contains("cannot open the interface"),
        "{log}"
    );
    let mut s = String::new();
    let _ = std::fs::File::open(dir.join("est.csv"))
        .unwrap()
        .read_to_string(&mut s);
    assert!(s.ends_with('\n'));
}
