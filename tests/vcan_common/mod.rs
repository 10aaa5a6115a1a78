//! Shared harness for the vcan tests: real SocketCAN on virtual interfaces `vcan0` and `vcan1`.
//!
//! A test file uses it with `mod vcan_common;` and starts each vcan test like this:
//!
//! ```ignore
//! #[test]
//! fn daemon_end_to_end() {
//!     let Some(env) = vcan_common::in_vcan_env_or_reexec("daemon_end_to_end") else {
//!         return; // ran inside the VM (and passed there), or skipped loudly
//!     };
//!     // vcan0 and vcan1 exist, are up and FD-capable (MTU 72); outputs go to env.work_dir
//!     env.link_down("vcan0");
//!     ...
//! }
//! ```
//!
//! [`in_vcan_env_or_reexec`] decides where the test body runs:
//! 1. `FUELTWIN_VCAN=1` (set by `tests/vcan/run-in-vm.sh` inside the VM, or by a developer whose
//!    machine has vcan0 and vcan1 and the right to change them): here.
//! 2. natively, where `ip link add type vcan` works (root or CAP_NET_ADMIN on a kernel with vcan):
//!    here, after creating vcan0 and vcan1 if they are missing;
//! 3. where qemu-system-x86_64 and the VM prepared by `tests/vcan/setup-vm.sh` are present:
//!    the test's own binary is re-run in the VM with `--exact NAME --nocapture`, and the test
//!    fails unless that run exits 0;
//! 4. otherwise the test prints a loud `SKIPPED` line and passes, unless
//!    `FUELTWIN_VCAN_REQUIRED=1`, when it fails instead.
//!
//! `FUELTWIN_VCAN=0` skips (loudly), `FUELTWIN_VCAN=vm` goes to the VM even where native vcan
//! works. The VM's serial output is captured like any test output: shown with `--nocapture` or
//! on failure.
//!
//! Notes for test writers:
//! - Inside the VM the host's root is mounted read-only: `env!("CARGO_BIN_EXE_fueltwin")`,
//!   `ip`, `canplayer`, `candump` and files under the repository work at their usual paths;
//!   write only to [`VcanEnv::work_dir`] (kept on the host: read-write 9p) or `/tmp` (the
//!   host's, under an overlay: writes stay in the VM's memory and go with it). The current
//!   directory is the one the test started in. The checkout may lie anywhere, `/tmp` included
//!   (`vm_runs_a_checkout_under_tmp` in `tests/vcan_harness.rs` checks that).
//! - Read while you send: a raw socket's receive buffer holds a few hundred frames, and the
//!   kernel drops what does not fit. Start a [`Collector`] before sending and pace bursts with
//!   [`send_paced`].
//! - A socket bound to an interface that goes down reports `ENETDOWN` once (on its next read or
//!   write, or to [`take_error`]), keeps its binding and works again when the interface comes
//!   back up; an interface that is deleted reports `ENODEV` and leaves the socket unbound:
//!   reopen it.
//! - One vcan test at a time holds the interfaces ([`VcanEnv`] holds a lock), so tests in the
//!   same binary that run in parallel wait for each other instead of taking links down under
//!   each other's feet.
#![allow(dead_code)]

use std::io::{self, Write};
use std::os::linux::net::SocketAddrExt;
use std::os::unix::net::{SocketAddr, UnixListener};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use socketcan::{CanFdSocket, CanSocket, Socket};

/// The two interfaces every vcan test may use.
pub const IFACES: [&str; 2] = ["vcan0", "vcan1"];
/// MTU of an interface that carries CAN FD frames (`CANFD_MTU`); classic CAN only is 16.
pub const CANFD_MTU: u32 = 72;
pub const CAN_MTU: u32 = 16;

/// Where the vcan test body runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Place {
    /// Inside the throwaway VM of `tests/vcan/run-in-vm.sh`.
    Vm,
    /// On this machine's own kernel.
    Native,
}

/// An environment with vcan0 and vcan1 up; holds the vcan lock for as long as it lives.
pub struct VcanEnv {
    pub place: Place,
    /// Writable directory for the test's outputs (on the host also when in the VM).
    pub work_dir: PathBuf,
    _lock: UnixListener,
}

/// The entry of every vcan test. `Some(env)`: run the test body here. `None`: nothing left to
/// do, because the test ran in the VM and passed there, or was skipped (with a loud line). Panics
/// when the run in the VM failed, and when skipping while `FUELTWIN_VCAN_REQUIRED=1`.
pub fn in_vcan_env_or_reexec(test_name: &str) -> Option<VcanEnv> {
    let mode = std::env::var("FUELTWIN_VCAN").unwrap_or_default();
    match mode.as_str() {
        "1" => {
            let place = if std::env::var_os("FUELTWIN_VCAN_VM").is_some() {
                Place::Vm
            } else {
                Place::Native
            };
            return Some(VcanEnv::enter(place));
        }
        "0" => {
            skip(test_name, "FUELTWIN_VCAN=0");
            return None;
        }
        _ => {}
    }
    if mode != "vm" && native_vcan_works() {
        return Some(VcanEnv::enter(Place::Native));
    }
    if let Err(why) = vm_available() {
        skip(
            test_name,
            &format!("no vcan and no VM (run tests/vcan/setup-vm.sh; {why})"),
        );
        return None;
    }
    run_in_vm(test_name);
    None
}

/// Reports a vcan test as skipped, loudly (past the output capture), or fails it when
/// `FUELTWIN_VCAN_REQUIRED=1`: a skip must never pass unseen.
pub fn skip(test_name: &str, why: &str) {
    let line = format!("SKIPPED: {test_name}: {why}");
    if std::env::var("FUELTWIN_VCAN_REQUIRED").as_deref() == Ok("1") {
        panic!("{line}, and FUELTWIN_VCAN_REQUIRED=1");
    }
    // Written to the real stderr, past the test harness's capture: a skip must be seen.
    let bar = "*".repeat(line.len().min(100));
    let _ = writeln!(io::stderr(), "\n{bar}\n{line}\n{bar}\n");
}

/// Can this machine's kernel make vcan interfaces, and may this process? Asked once.
pub fn native_vcan_works() -> bool {
    static WORKS: OnceLock<bool> = OnceLock::new();
    *WORKS.get_or_init(|| {
        let probe = format!("ftprobe{}", std::process::id() % 100_000);
        let ok = ip_quiet(&["link", "add", "dev", &probe, "type", "vcan"]).is_ok();
        if ok {
            let _ = ip_quiet(&["link", "del", "dev", &probe]);
        }
        ok
    })
}

/// The repository root (where `tests/vcan/` lives).
pub fn repo_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The VM cache dir: `FUELTWIN_VM_DIR` or `target/vcan-vm` under the repository.
pub fn vm_dir() -> PathBuf {
    std::env::var_os("FUELTWIN_VM_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_dir().join("target/vcan-vm"))
}

/// `Ok` when qemu and a prepared VM are present, else what is missing.
pub fn vm_available() -> Result<(), String> {
    if !has_command("qemu-system-x86_64") {
        return Err("qemu-system-x86_64 not found".into());
    }
    let dir = vm_dir();
    for f in ["ready", "vmlinux", "initramfs.cpio"] {
        if !dir.join(f).is_file() {
            return Err(format!("no {}", dir.join(f).display()));
        }
    }
    Ok(())
}

/// Re-runs this test binary's `test_name` inside the VM and asserts it exited 0.
fn run_in_vm(test_name: &str) {
    let exe = std::env::current_exe().expect("current test executable");
    let script = repo_dir().join("tests/vcan/run-in-vm.sh");
    let start = Instant::now();
    let out = Command::new("bash")
        .arg(&script)
        .arg(&exe)
        .args(["--exact", test_name, "--nocapture", "--test-threads=1"])
        .output()
        .unwrap_or_else(|e| panic!("cannot start {}: {e}", script.display()));
    // Through print!, so that the test harness captures it like the test's own output; marked,
    // so that the inner test runner's lines are not taken for this one's.
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        println!("[vm] {line}");
    }
    for line in String::from_utf8_lossy(&out.stderr).lines() {
        println!("[vm] {line}");
    }
    println!(
        "vcan: {test_name} ran in the VM: {} in {:.1} s",
        out.status,
        start.elapsed().as_secs_f64()
    );
    assert!(
        out.status.success(),
        "{test_name} failed inside the VM ({}); its output is above",
        out.status
    );
}

impl VcanEnv {
    /// Takes the vcan lock, then makes sure vcan0 and vcan1 exist, are up and carry FD frames.
    fn enter(place: Place) -> VcanEnv {
        let lock = take_lock(Duration::from_secs(600));
        let work_dir = match std::env::var_os("FUELTWIN_VCAN_WORK") {
            Some(dir) => PathBuf::from(dir),
            None => {
                let dir =
                    std::env::temp_dir().join(format!("fueltwin-vcan-{}", std::process::id()));
                std::fs::create_dir_all(&dir).expect("create vcan work dir");
                dir
            }
        };
        let env = VcanEnv {
            place,
            work_dir,
            _lock: lock,
        };
        env.reset();
        env
    }

    /// vcan0 and vcan1 present, up and FD-capable, whatever an earlier test left.
    pub fn reset(&self) {
        for iface in IFACES {
            if !iface_exists(iface) {
                self.create(iface);
            }
            if iface_mtu(iface) != Some(CANFD_MTU) {
                self.set_mtu(iface, CANFD_MTU);
            }
            self.link_up(iface);
        }
    }

    /// Runs `ip ARGS...`; the error carries ip's message.
    pub fn ip(&self, args: &[&str]) -> Result<(), String> {
        ip_quiet(args)
    }

    pub fn link_down(&self, iface: &str) {
        self.ip(&["link", "set", "dev", iface, "down"])
            .unwrap_or_else(|e| panic!("{iface} down: {e}"));
    }

    pub fn link_up(&self, iface: &str) {
        self.ip(&["link", "set", "dev", iface, "up"])
            .unwrap_or_else(|e| panic!("{iface} up: {e}"));
    }

    /// Sets the MTU (16: classic CAN only, 72: CAN FD); vcan wants the link down for that, and
    /// it comes back up.
    pub fn set_mtu(&self, iface: &str, mtu: u32) {
        self.link_down(iface);
        self.ip(&["link", "set", "dev", iface, "mtu", &mtu.to_string()])
            .unwrap_or_else(|e| panic!("{iface} mtu {mtu}: {e}"));
        self.link_up(iface);
    }

    /// Creates a vcan interface (down; [`Self::link_up`] it).
    pub fn create(&self, iface: &str) {
        self.ip(&["link", "add", "dev", iface, "type", "vcan"])
            .unwrap_or_else(|e| panic!("add {iface}: {e}"));
    }

    pub fn delete(&self, iface: &str) {
        self.ip(&["link", "del", "dev", iface])
            .unwrap_or_else(|e| panic!("delete {iface}: {e}"));
    }

    /// A path in the work dir.
    pub fn work_path(&self, name: &str) -> PathBuf {
        self.work_dir.join(name)
    }
}

/// One vcan test at a time per network namespace: an abstract Unix socket name is the lock
/// (freed by the kernel when the holder exits, however it exits).
fn take_lock(timeout: Duration) -> UnixListener {
    let addr = SocketAddr::from_abstract_name(b"fueltwin-vcan-lock").expect("abstract name");
    let start = Instant::now();
    loop {
        match UnixListener::bind_addr(&addr) {
            Ok(l) => return l,
            Err(e) if e.kind() == io::ErrorKind::AddrInUse && start.elapsed() < timeout => {
                std::thread::sleep(Duration::from_millis(50));
            }
            Err(e) => panic!("vcan lock: {e}"),
        }
    }
}

fn ip_quiet(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("cannot run ip: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(String::from_utf8_lossy(&out.stderr).trim().to_string())
    }
}

fn sys_net(iface: &str, attr: &str) -> Option<String> {
    std::fs::read_to_string(Path::new("/sys/class/net").join(iface).join(attr))
        .ok()
        .map(|s| s.trim().to_string())
}

pub fn iface_exists(iface: &str) -> bool {
    Path::new("/sys/class/net").join(iface).exists()
}

/// Link type 280 is ARPHRD_CAN.
pub fn iface_is_can(iface: &str) -> bool {
    sys_net(iface, "type").as_deref() == Some("280")
}

pub fn iface_is_up(iface: &str) -> bool {
    sys_net(iface, "flags")
        .and_then(|f| u32::from_str_radix(f.trim_start_matches("0x"), 16).ok())
        .is_some_and(|f| f & 1 != 0)
}

pub fn iface_mtu(iface: &str) -> Option<u32> {
    sys_net(iface, "mtu").and_then(|m| m.parse().ok())
}

/// Is `name` an executable on PATH?
pub fn has_command(name: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|path| {
        std::env::split_paths(&path).any(|dir| {
            let p = dir.join(name);
            p.is_file()
                && std::fs::metadata(&p).is_ok_and(|m| {
                    use std::os::unix::fs::PermissionsExt;
                    m.permissions().mode() & 0o111 != 0
                })
        })
    })
}

/// Classic CAN socket on `iface` with a 2 s read timeout (reads never hang a test).
pub fn open_can(iface: &str) -> CanSocket {
    let s = CanSocket::open(iface).unwrap_or_else(|e| panic!("open CAN socket on {iface}: {e}"));
    s.set_read_timeout(Duration::from_secs(2))
        .expect("read timeout");
    s
}

/// CAN FD socket (reads and writes classic and FD frames) on `iface`, 2 s read timeout.
pub fn open_can_fd(iface: &str) -> CanFdSocket {
    let s =
        CanFdSocket::open(iface).unwrap_or_else(|e| panic!("open CAN FD socket on {iface}: {e}"));
    s.set_read_timeout(Duration::from_secs(2))
        .expect("read timeout");
    s
}

/// Polls `f` every 10 ms until it is true or `timeout` passes; returns its last answer.
pub fn wait_until(timeout: Duration, mut f: impl FnMut() -> bool) -> bool {
    let start = Instant::now();
    loop {
        if f() {
            return true;
        }
        if start.elapsed() >= timeout {
            return false;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Takes (reads and clears) the socket's pending error, as `SO_ERROR` does: after a link went
/// down and up, a socket that has not read or written since still holds `ENETDOWN`.
pub fn take_error<S: Socket>(sock: &S) -> Option<i32> {
    match sock.as_raw_socket().take_error() {
        Ok(e) => e.and_then(|e| e.raw_os_error()),
        Err(e) => panic!("SO_ERROR: {e}"),
    }
}

/// Errno values (Linux) that vcan tests look for.
pub mod errno {
    pub const ENXIO: i32 = 6;
    pub const ENODEV: i32 = 19;
    pub const EINVAL: i32 = 22;
    pub const ENETDOWN: i32 = 100;
    pub const ENOBUFS: i32 = 105;
}

/// What a [`Collector`] read: frames in order, and the errors it met on the way.
pub struct Collected<T> {
    pub frames: Vec<T>,
    pub errors: Vec<io::Error>,
}

/// Reads frames from a socket on its own thread, from before the first frame is sent, so that a
/// burst never overflows the socket's receive buffer.
pub struct Collector<T> {
    count: Arc<AtomicUsize>,
    stop: Arc<AtomicBool>,
    handle: JoinHandle<Collected<T>>,
}

impl<T: Send + 'static> Collector<T> {
    /// Starts reading `sock` until `want` frames arrived, [`Self::stop`] is called or `timeout`
    /// passed.
    pub fn start<S>(sock: S, want: usize, timeout: Duration) -> Collector<T>
    where
        S: Socket<FrameType = T> + Send + 'static,
    {
        let count = Arc::new(AtomicUsize::new(0));
        let stop = Arc::new(AtomicBool::new(false));
        let (c, s) = (count.clone(), stop.clone());
        let handle = std::thread::spawn(move || {
            let start = Instant::now();
            let mut got = Collected {
                frames: Vec::with_capacity(want),
                errors: Vec::new(),
            };
            while got.frames.len() < want && !s.load(Ordering::Relaxed) && start.elapsed() < timeout
            {
                match sock.read_frame_timeout(Duration::from_millis(20)) {
                    Ok(f) => {
                        got.frames.push(f);
                        c.store(got.frames.len(), Ordering::Release);
                    }
                    Err(e)
                        if matches!(
                            e.kind(),
                            io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock
                        ) => {}
                    Err(e) => got.errors.push(e),
                }
            }
            got
        });
        Collector {
            count,
            stop,
            handle,
        }
    }

    /// Frames read so far.
    pub fn received(&self) -> usize {
        self.count.load(Ordering::Acquire)
    }

    /// Waits for the end (`want` frames or the timeout).
    pub fn wait(self) -> Collected<T> {
        self.handle.join().expect("collector thread")
    }

    /// Stops now and returns what was read.
    pub fn stop(self) -> Collected<T> {
        self.stop.store(true, Ordering::Relaxed);
        self.wait()
    }
}

/// Sends `frames` on `tx`, never more than `window` ahead of what `collector` has read (so a
/// burst of thousands of frames arrives whole even on a one-CPU VM). Retries on ENOBUFS. Panics
/// if the collector stalls for 5 s or a write fails otherwise. Returns the number sent.
pub fn send_paced<S, F, T>(
    tx: &S,
    frames: impl IntoIterator<Item = F>,
    collector: &Collector<T>,
    window: usize,
) -> usize
where
    S: Socket,
    F: Into<S::FrameType> + socketcan::frame::AsPtr,
    T: Send + 'static,
{
    let mut sent = 0usize;
    for frame in frames {
        let mut stalled = Instant::now();
        let mut last = collector.received();
        while sent - collector.received().min(sent) >= window {
            let now = collector.received();
            if now != last {
                last = now;
                stalled = Instant::now();
            }
            assert!(
                stalled.elapsed() < Duration::from_secs(5),
                "receiver stalled at {now} of {sent} frames sent"
            );
            std::thread::yield_now();
        }
        loop {
            match tx.write_frame(&frame) {
                Ok(()) => break,
                Err(e) if e.raw_os_error() == Some(errno::ENOBUFS) => {
                    std::thread::sleep(Duration::from_micros(200));
                }
                Err(e) => panic!("write of frame {sent}: {e}"),
            }
        }
        sent += 1;
    }
    sent
}
