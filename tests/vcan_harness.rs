//! The vcan harness and its self-test.
//!
//! The reusable part lives in `tests/vcan_common/mod.rs`: a vcan test file says
//! `mod vcan_common;` and starts each test with
//! `let Some(env) = vcan_common::in_vcan_env_or_reexec("test_name") else { return };`
//! (see that module's documentation). Where the body then runs:
//! natively where this kernel makes vcan interfaces and the process may (root / CAP_NET_ADMIN),
//! inside a throwaway qemu VM where `tests/vcan/setup-vm.sh` has prepared one (the test binary
//! re-runs itself there through `tests/vcan/run-in-vm.sh`), else nowhere, with a loud SKIPPED.
//!
//! `vcan_selftest` checks that the environment is real SocketCAN: raw sockets on both
//! interfaces, classic, extended, remote and FD frames, isolation between the interfaces,
//! filters, a burst read while it is sent, an MTU change, an interface taken down and up
//! (errors, then recovery) and one deleted and made again.
//!
//! `vm_runs_a_checkout_under_tmp` checks the VM itself where the checkout lies under `/tmp` (a
//! common place to clone): the VM once mounted a fresh tmpfs there, which hid the checkout's
//! binaries and the run's command script (exit 127 inside the VM).

mod vcan_common;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use socketcan::id::FdFlags;
use socketcan::{
    CanAnyFrame, CanFdFrame, CanFilter, CanFrame, EmbeddedFrame, ExtendedId, Socket, SocketOptions,
    StandardId,
};
use vcan_common::{errno, Collector, VcanEnv, CANFD_MTU, CAN_MTU};

type Check = fn(&VcanEnv);

#[test]
fn vcan_selftest() {
    let Some(env) = vcan_common::in_vcan_env_or_reexec("vcan_selftest") else {
        return;
    };
    let start = Instant::now();
    println!(
        "vcan_selftest: running {:?}, kernel {}, work dir {}",
        env.place,
        std::fs::read_to_string("/proc/sys/kernel/osrelease")
            .unwrap_or_default()
            .trim(),
        env.work_dir.display()
    );
    let checks: [(&str, Check); 8] = [
        ("interfaces", interfaces),
        ("classic frames", classic_frames),
        ("filters", filters),
        ("burst read while sending", burst),
        ("CAN FD frames and MTU", fd_frames_and_mtu),
        ("interface down and up", down_and_up),
        ("interface deleted and made again", delete_and_recreate),
        ("work dir writable", work_dir),
    ];
    for (name, check) in checks {
        let t = Instant::now();
        check(&env);
        env.reset();
        println!(
            "vcan_selftest: ok   {name} ({:.0} ms)",
            t.elapsed().as_secs_f64() * 1e3
        );
    }
    println!(
        "vcan_selftest: all {} checks passed in {:.2} s",
        checks.len(),
        start.elapsed().as_secs_f64()
    );
}

/// A throwaway checkout layout under `/tmp`: the VM scripts in `tests/vcan/`, the VM cache in
/// `target/vcan-vm/` (so the run's command script lands under `/tmp` too), a data file and a
/// probe script; the probe runs in the VM from there, as a test binary of a checkout under `/tmp`
/// would, and must see its directory, its data and vcan0, and write to the work dir and `/tmp`.
#[test]
fn vm_runs_a_checkout_under_tmp() {
    const NAME: &str = "vm_runs_a_checkout_under_tmp";
    if std::env::var("FUELTWIN_VCAN").as_deref() == Ok("0") {
        vcan_common::skip(NAME, "FUELTWIN_VCAN=0");
        return;
    }
    if let Err(why) = vcan_common::vm_available() {
        if vcan_common::native_vcan_works() {
            // The vcan tests run natively here; the VM is not what they need.
            println!("{NAME}: no VM ({why}), vcan tests run natively: nothing to check");
        } else {
            vcan_common::skip(NAME, &format!("no VM (run tests/vcan/setup-vm.sh; {why})"));
        }
        return;
    }
    // Under /tmp itself, not temp_dir(): TMPDIR may point elsewhere, and /tmp is the point.
    let root = Path::new("/tmp").join(format!("fueltwin-vm-tmp-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let checkout = root.join("checkout");
    let scripts = checkout.join("tests/vcan");
    let cache = checkout.join("target/vcan-vm");
    std::fs::create_dir_all(&scripts).expect("make the checkout under /tmp");
    std::fs::create_dir_all(&cache).expect("make its VM cache");
    let repo = vcan_common::repo_dir();
    for f in ["run-in-vm.sh", "setup-vm.sh", "init.sh"] {
        // (run-in-vm.sh checks the VM's stamp against setup-vm.sh and init.sh beside it)
        std::fs::copy(repo.join("tests/vcan").join(f), scripts.join(f)).expect("copy VM script");
    }
    let vm = vcan_common::vm_dir();
    std::fs::copy(vm.join("ready"), cache.join("ready")).expect("copy the VM stamp");
    for f in ["vmlinux", "initramfs.cpio"] {
        // Read by qemu on the host: links will do.
        std::os::unix::fs::symlink(vm.join(f), cache.join(f)).expect("link the VM image");
    }
    std::fs::write(checkout.join("data.txt"), "data under /tmp\n").expect("write data");
    let probe = checkout.join("probe.sh");
    // Written in the VM to a host dir under /tmp: must work, and stay in the VM.
    let scratch = root.join("scratch.txt");
    std::fs::write(
        &probe,
        format!(
            "#!/bin/sh\nset -e\n\
             echo \"probe: cwd $(pwd)\"\n\
             cat data.txt\n\
             ip link show vcan0 >/dev/null\n\
             echo scratch >{}\n\
             echo \"work ok\" >\"$FUELTWIN_VCAN_WORK/result.txt\"\n",
            scratch.display()
        ),
    )
    .expect("write probe");
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&probe, std::fs::Permissions::from_mode(0o755)).expect("chmod");
    let work = root.join("work");
    std::fs::create_dir_all(&work).expect("make the work dir");

    let start = Instant::now();
    let out = Command::new("bash")
        .arg(scripts.join("run-in-vm.sh"))
        .arg("--work")
        .arg(&work)
        .arg("./probe.sh")
        .current_dir(&checkout)
        .env_remove("FUELTWIN_VM_DIR") // the cache is the checkout's, under /tmp
        .output()
        .expect("start run-in-vm.sh");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    for line in text.lines() {
        println!("[vm] {line}");
    }
    println!(
        "{NAME}: {} in {:.1} s",
        out.status,
        start.elapsed().as_secs_f64()
    );
    let where_ = format!("(kept: {})", root.display());
    assert!(out.status.success(), "probe failed in the VM {where_}");
    assert!(
        text.contains(&format!("probe: cwd {}", checkout.display())),
        "probe ran elsewhere {where_}"
    );
    assert!(text.contains("data under /tmp"), "data not read {where_}");
    assert_eq!(
        std::fs::read_to_string(work.join("result.txt"))
            .ok()
            .as_deref(),
        Some("work ok\n"),
        "work dir not written {where_}"
    );
    assert!(
        !scratch.exists(),
        "the VM's /tmp writes reached the host {where_}"
    );
    std::fs::remove_dir_all(&root).expect("clean up under /tmp");
}

fn std_id(id: u16) -> StandardId {
    StandardId::new(id).expect("standard id")
}

fn ext_id(id: u32) -> ExtendedId {
    ExtendedId::new(id).expect("extended id")
}

fn data(id: u16, bytes: &[u8]) -> CanFrame {
    CanFrame::new(std_id(id), bytes).expect("frame")
}

/// Expects no frame on `sock` within `within`.
fn assert_silent<S: Socket>(sock: &S, within: Duration, what: &str)
where
    S::FrameType: std::fmt::Debug,
{
    match sock.read_frame_timeout(within) {
        Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
        other => panic!("{what}: expected nothing, got {other:?}"),
    }
}

fn interfaces(_env: &VcanEnv) {
    for iface in vcan_common::IFACES {
        assert!(vcan_common::iface_exists(iface), "{iface} missing");
        assert!(
            vcan_common::iface_is_can(iface),
            "{iface} is not a CAN link"
        );
        assert!(vcan_common::iface_is_up(iface), "{iface} is not up");
        assert_eq!(
            vcan_common::iface_mtu(iface),
            Some(CANFD_MTU),
            "{iface} MTU"
        );
    }
}

fn classic_frames(_env: &VcanEnv) {
    let tx = vcan_common::open_can("vcan0");
    let rx = vcan_common::open_can("vcan0");
    let other = vcan_common::open_can("vcan1");
    let frames = [
        data(0x123, &[1, 2, 3, 4, 5, 6, 7, 8]),
        data(0x7ff, &[]),
        CanFrame::new(ext_id(0x18fe_f100), &[0xde, 0xad, 0xbe, 0xef]).expect("frame"),
        CanFrame::new_remote(std_id(0x7df), 8).expect("remote frame"),
    ];
    for f in &frames {
        tx.write_frame(f).expect("write");
    }
    for f in &frames {
        let got = rx.read_frame().expect("read on vcan0");
        assert_eq!(&got, f);
    }
    assert!(frames[2].is_extended() && frames[3].is_remote_frame());
    // vcan1 is another bus; the sender does not hear itself unless it asks to.
    assert_silent(
        &other,
        Duration::from_millis(100),
        "vcan1 while vcan0 talks",
    );
    assert_silent(&tx, Duration::from_millis(50), "sender, own frames off");
    tx.set_recv_own_msgs(true).expect("recv own msgs");
    tx.write_frame(&frames[0]).expect("write");
    assert_eq!(tx.read_frame().expect("own frame"), frames[0]);
    assert_eq!(rx.read_frame().expect("read"), frames[0]);

    // And the other way round, on vcan1.
    let tx1 = vcan_common::open_can("vcan1");
    tx1.write_frame(&data(0x321, &[9])).expect("write vcan1");
    assert_eq!(other.read_frame().expect("read vcan1"), data(0x321, &[9]));
    assert_silent(&rx, Duration::from_millis(100), "vcan0 while vcan1 talks");
}

fn filters(_env: &VcanEnv) {
    let tx = vcan_common::open_can("vcan0");
    let rx = vcan_common::open_can("vcan0");
    // Standard ids 0x100..=0x1ff only.
    rx.set_filters(&[CanFilter::new(0x100, 0x700)])
        .expect("filter");
    for id in [0x0ff, 0x100, 0x1a5, 0x200, 0x1ff] {
        tx.write_frame(&data(id, &[id as u8])).expect("write");
    }
    for id in [0x100, 0x1a5, 0x1ff] {
        assert_eq!(rx.read_frame().expect("read"), data(id, &[id as u8]));
    }
    assert_silent(&rx, Duration::from_millis(100), "filtered socket");
}

fn burst(_env: &VcanEnv) {
    const N: usize = 5000;
    let tx = vcan_common::open_can("vcan0");
    let rx = vcan_common::open_can("vcan0");
    let collector = Collector::start(rx, N, Duration::from_secs(60));
    let frames = (0..N).map(|i| data((i % 0x800) as u16, &(i as u32).to_le_bytes()));
    let t = Instant::now();
    let sent = vcan_common::send_paced(&tx, frames, &collector, 128);
    let got = collector.wait();
    let secs = t.elapsed().as_secs_f64();
    assert_eq!(sent, N);
    assert!(got.errors.is_empty(), "read errors: {:?}", got.errors);
    assert_eq!(got.frames.len(), N, "frames lost");
    for (i, f) in got.frames.iter().enumerate() {
        assert_eq!(
            f.data(),
            &(i as u32).to_le_bytes(),
            "frame {i} out of order"
        );
    }
    println!(
        "vcan_selftest:      {N} frames in {secs:.2} s ({:.0} frames/s)",
        N as f64 / secs
    );
}

fn fd_frames_and_mtu(env: &VcanEnv) {
    let tx = vcan_common::open_can_fd("vcan0");
    let rx = vcan_common::open_can_fd("vcan0");
    let classic_rx = vcan_common::open_can("vcan0");
    let payload: Vec<u8> = (0..64).collect();
    let fd = CanFdFrame::with_flags(ext_id(0x1abc_def0), &payload, FdFlags::BRS).expect("FD");
    tx.write_frame(&fd).expect("write FD frame");
    tx.write_frame(&data(0x42, &[4, 2]))
        .expect("write classic on FD socket");
    match rx.read_frame().expect("read FD") {
        CanAnyFrame::Fd(got) => {
            assert_eq!(got.data(), &payload[..]);
            assert!(got.is_brs(), "BRS flag lost");
            assert_eq!(got, fd);
        }
        other => panic!("expected an FD frame, got {other:?}"),
    }
    assert_eq!(
        rx.read_frame().expect("read"),
        CanAnyFrame::from(data(0x42, &[4, 2]))
    );
    // A classic socket does not see FD frames, only the classic one.
    assert_eq!(classic_rx.read_frame().expect("read"), data(0x42, &[4, 2]));

    // Classic CAN only: FD frames are refused at the interface.
    env.set_mtu("vcan0", CAN_MTU);
    assert_eq!(vcan_common::iface_mtu("vcan0"), Some(CAN_MTU));
    // The MTU change took the link down and up: each socket holds one ENETDOWN.
    for s in [&tx, &rx] {
        assert_eq!(vcan_common::take_error(s), Some(errno::ENETDOWN));
        assert_eq!(vcan_common::take_error(s), None);
    }
    let err = tx
        .write_frame(&fd)
        .expect_err("FD frame on a classic-only link");
    assert_eq!(err.raw_os_error(), Some(errno::EINVAL), "{err}");
    tx.write_frame(&data(0x43, &[]))
        .expect("classic still goes");
    assert_eq!(
        rx.read_frame().expect("read"),
        CanAnyFrame::from(data(0x43, &[]))
    );
    env.set_mtu("vcan0", CANFD_MTU);
    for s in [&tx, &rx] {
        assert_eq!(vcan_common::take_error(s), Some(errno::ENETDOWN));
    }
    tx.write_frame(&fd).expect("FD again");
    assert_eq!(rx.read_frame().expect("read"), CanAnyFrame::from(fd));
}

fn down_and_up(env: &VcanEnv) {
    let tx = vcan_common::open_can("vcan0");
    let reader = vcan_common::open_can("vcan0"); // reads while the link is down
    let idle = vcan_common::open_can("vcan0"); // reads only after it is back
    let vcan1 = vcan_common::open_can("vcan1");
    env.link_down("vcan0");
    assert!(!vcan_common::iface_is_up("vcan0"));

    let err = tx
        .write_frame(&data(0x100, &[1]))
        .expect_err("write on a down link");
    assert_eq!(err.raw_os_error(), Some(errno::ENETDOWN), "write: {err}");
    let err = reader
        .read_frame_timeout(Duration::from_secs(1))
        .expect_err("read on a down link");
    assert_eq!(err.raw_os_error(), Some(errno::ENETDOWN), "read: {err}");
    // The error is reported once; then reads just wait.
    assert_silent(&reader, Duration::from_millis(100), "reader on a down link");
    // The other bus is unaffected.
    let tx1 = vcan_common::open_can("vcan1");
    tx1.write_frame(&data(0x200, &[2]))
        .expect("vcan1 while vcan0 is down");
    assert_eq!(vcan1.read_frame().expect("read vcan1"), data(0x200, &[2]));

    env.link_up("vcan0");
    // The same sockets work again: no reopen needed.
    tx.write_frame(&data(0x101, &[3])).expect("write after up");
    assert_eq!(
        reader.read_frame().expect("reader after up"),
        data(0x101, &[3])
    );
    // A socket that had not looked yet hears of the outage once, then gets the frame.
    let err = idle.read_frame().expect_err("pending ENETDOWN");
    assert_eq!(err.raw_os_error(), Some(errno::ENETDOWN), "idle: {err}");
    assert_eq!(idle.read_frame().expect("idle after up"), data(0x101, &[3]));
}

fn delete_and_recreate(env: &VcanEnv) {
    let old = vcan_common::open_can("vcan1");
    env.delete("vcan1");
    assert!(!vcan_common::iface_exists("vcan1"));
    let err = old
        .read_frame_timeout(Duration::from_secs(1))
        .expect_err("read on a deleted link");
    assert_eq!(err.raw_os_error(), Some(errno::ENODEV), "read: {err}");
    let err = socketcan::CanSocket::open("vcan1").expect_err("open a missing interface");
    assert!(err.raw_os_error().is_some(), "{err}");

    env.create("vcan1");
    env.link_up("vcan1");
    // The old socket is unbound now: it hears nothing; a new one works.
    let tx = vcan_common::open_can("vcan1");
    let rx = vcan_common::open_can("vcan1");
    tx.write_frame(&data(0x555, &[5]))
        .expect("write on the new vcan1");
    assert_eq!(
        rx.read_frame().expect("read on the new vcan1"),
        data(0x555, &[5])
    );
    assert_silent(
        &old,
        Duration::from_millis(100),
        "socket of the deleted vcan1",
    );
}

fn work_dir(env: &VcanEnv) {
    let p = env.work_path("vcan-selftest.txt");
    std::fs::write(&p, "written by vcan_selftest\n").expect("write in the work dir");
    assert_eq!(
        std::fs::read_to_string(&p).expect("read back"),
        "written by vcan_selftest\n"
    );
    std::fs::remove_file(&p).expect("remove");
}
