//! The candump reader and writer: every frame kind, the lenient input they normalise, bad
//! and overlong lines, I/O errors.

use super::*;
use crate::can::frame::{CanFrame, Direction, InterfaceId, LogRecord};

fn parse(s: &str) -> ParsedLine<'_> {
    parse_line(s.as_bytes()).unwrap_or_else(|e| panic!("{s:?}: {e}"))
}

fn kind(s: &str) -> CandumpErrorKind {
    parse_line(s.as_bytes()).expect_err(s)
}

fn write_one(p: &ParsedLine<'_>) -> String {
    let mut w = CandumpWriter::new(Vec::new());
    w.write_frame(p.timestamp_us, p.interface, &p.frame, p.direction)
        .unwrap();
    String::from_utf8(w.into_inner()).unwrap()
}

#[test]
fn classic_standard_frame() {
    let p = parse("(1436509052.249713) vcan0 123#DEADBEEF");
    assert_eq!(p.timestamp_us, 1_436_509_052_249_713);
    assert_eq!(p.interface, "vcan0");
    assert_eq!(p.frame.id(), 0x123);
    assert!(!p.frame.is_extended());
    assert_eq!(p.frame.data(), &[0xDE, 0xAD, 0xBE, 0xEF]);
    assert_eq!(p.direction, None);
}

#[test]
fn extended_id_has_eight_digits() {
    let p = parse("(1.000000) can1 12345678#01");
    assert!(p.frame.is_extended());
    assert_eq!(p.frame.id(), 0x1234_5678);
    let p = parse("(1.000000) can1 00000123#");
    assert!(p.frame.is_extended());
    assert_eq!(p.frame.id(), 0x123);
    assert!(p.frame.is_empty());
    assert!(matches!(
        kind("(1.0) can0 1234#00"),
        CandumpErrorKind::BadId(_)
    ));
    assert!(matches!(
        kind("(1.0) can0 800#00"),
        CandumpErrorKind::BadId(_)
    ));
    assert!(matches!(
        kind("(1.0) can0 80000001#00"),
        CandumpErrorKind::BadId(_)
    ));
}

#[test]
fn fd_frame_with_flags_and_64_bytes() {
    let data = "00112233445566778899AABBCCDDEEFF".repeat(4);
    let line = format!("(1.500000) can0 123##1{data}");
    let p = parse(&line);
    assert!(p.frame.is_fd());
    assert!(p.frame.brs() && !p.frame.esi());
    assert_eq!(p.frame.len(), 64);
    assert_eq!(p.frame.data()[17], 0x11);
    assert_eq!(write_one(&p), format!("{line}\n"));
    let too_long = format!("(1.5) can0 123##1{data}00");
    assert!(matches!(
        kind(&too_long),
        CandumpErrorKind::TooManyDataBytes { max: 64, .. }
    ));
    assert!(matches!(
        kind("(1.5) can0 123##"),
        CandumpErrorKind::BadFdFlags
    ));
    assert!(matches!(
        kind("(1.5) can0 123##G00"),
        CandumpErrorKind::BadFdFlags
    ));
}

#[test]
fn remote_frames_with_and_without_length() {
    let p = parse("(2.0) can0 123#R");
    assert!(p.frame.is_remote());
    assert_eq!(p.frame.len(), 0);
    let p = parse("(2.0) can0 123#R5");
    assert_eq!(p.frame.len(), 5);
    assert!(p.frame.data().is_empty());
    assert_eq!(write_one(&p), "(2.000000) can0 123#R5\n");
    assert!(matches!(
        kind("(2.0) can0 123#R9"),
        CandumpErrorKind::BadRemoteLength
    ));
    assert!(matches!(
        kind("(2.0) can0 123#R55"),
        CandumpErrorKind::BadRemoteLength
    ));
}

#[test]
fn error_frame_by_flag_in_id() {
    let p = parse("(3.000000) can0 20000080#0000000000000000");
    assert!(p.frame.is_error());
    assert!(!p.frame.is_extended());
    assert_eq!(p.frame.id(), 0x80);
    assert_eq!(write_one(&p), "(3.000000) can0 20000080#0000000000000000\n");
}

#[test]
fn direction_flag_after_frame() {
    let p = parse("(1.0) can0 123#11 R");
    assert_eq!(p.direction, Some(Direction::Rx));
    let p = parse("(1.0) can0 123#11 T");
    assert_eq!(p.direction, Some(Direction::Tx));
    assert_eq!(write_one(&p), "(1.000000) can0 123#11 T\n");
    assert!(matches!(
        kind("(1.0) can0 123#11 X"),
        CandumpErrorKind::TrailingText(_)
    ));
    assert!(matches!(
        kind("(1.0) can0 123#11 R R"),
        CandumpErrorKind::TrailingText(_)
    ));
}

#[test]
fn raw_dlc_form() {
    let p = parse("(1.000000) can0 123#1122334455667788_C");
    assert_eq!(p.frame.raw_dlc(), 0xC);
    assert_eq!(write_one(&p), "(1.000000) can0 123#1122334455667788_C\n");
    assert!(matches!(
        kind("(1.0) can0 123#11_C"),
        CandumpErrorKind::BadRawDlc
    ));
    assert!(matches!(
        kind("(1.0) can0 123#1122334455667788_8"),
        CandumpErrorKind::BadRawDlc
    ));
}

#[test]
fn data_errors_are_named() {
    assert!(matches!(
        kind("(1.0) can0 123#ABC"),
        CandumpErrorKind::OddHexDigits
    ));
    assert!(matches!(
        kind("(1.0) can0 123#ZZ"),
        CandumpErrorKind::BadHexDigit { found: 'Z' }
    ));
    assert!(matches!(
        kind("(1.0) can0 123#001122334455667788"),
        CandumpErrorKind::TooManyDataBytes { len: 9, max: 8, .. }
    ));
    assert!(matches!(
        kind("1.0 can0 123#00"),
        CandumpErrorKind::MissingTimestamp
    ));
    assert!(matches!(
        kind("(1.x) can0 123#00"),
        CandumpErrorKind::BadTimestamp(_)
    ));
    assert!(matches!(
        kind("(.5) can0 123#00"),
        CandumpErrorKind::BadTimestamp(_)
    ));
    assert!(matches!(kind("(1.5)"), CandumpErrorKind::MissingInterface));
    assert!(matches!(kind("(1.5) can0"), CandumpErrorKind::MissingFrame));
    assert!(matches!(kind("(1.5) can0 123"), CandumpErrorKind::BadId(_)));
    assert!(matches!(
        kind("(99999999999999999999.5) can0 123#"),
        CandumpErrorKind::BadTimestamp(_)
    ));
}

#[test]
fn lenient_input_is_normalised() {
    let p = parse("  (1.5)   can0\t123#de.ad.be.ef  \r");
    assert_eq!(p.timestamp_us, 1_500_000);
    assert_eq!(p.frame.data(), &[0xDE, 0xAD, 0xBE, 0xEF]);
    assert_eq!(write_one(&p), "(1.500000) can0 123#DEADBEEF\n");
    let p = parse("(0000000001.123456789) can0 123#");
    assert_eq!(p.timestamp_us, 1_123_456);
}

#[test]
fn reader_reports_bad_lines_and_goes_on() {
    let input = b"(1.0) can0 123#00\nbad\n\n(2.0) can1 456#R\n(3.0) can0 7FF#0011 R";
    let mut reader = CandumpReader::new(&input[..]);
    let a = reader.next().unwrap().unwrap();
    assert_eq!(a.frame.id(), 0x123);
    let e = reader.next().unwrap().unwrap_err();
    assert_eq!(e.line, 2);
    assert!(e
        .to_string()
        .starts_with("candump line 2: missing time stamp"));
    let b = reader.next().unwrap().unwrap();
    assert_eq!(reader.interface_name(b.interface), Some("can1"));
    let c = reader.next().unwrap().unwrap();
    assert_eq!(c.interface, a.interface);
    assert_eq!(c.direction, Some(Direction::Rx));
    assert!(reader.next().is_none());
    assert_eq!(reader.line_number(), 5);
}

#[test]
fn overlong_lines_are_skipped_without_storing_them() {
    let mut input = Vec::new();
    input.extend_from_slice(b"(1.0) can0 123#00\n");
    input.extend_from_slice(&[b'A'; 100_000]);
    input.extend_from_slice(b"\n(2.0) can0 124#01\n");
    // A tiny BufReader capacity makes the long line arrive in many pieces.
    let buffered = io::BufReader::with_capacity(7, &input[..]);
    let mut reader = CandumpReader::with_max_line_len(buffered, 64);
    assert!(reader.next().unwrap().is_ok());
    let e = reader.next().unwrap().unwrap_err();
    assert!(matches!(e.kind, CandumpErrorKind::LineTooLong { max: 64 }));
    assert_eq!(e.line, 2);
    assert!(reader.lines.buf.capacity() < 1024);
    assert_eq!(reader.next().unwrap().unwrap().frame.id(), 0x124);
    assert!(reader.next().is_none());
}

#[test]
fn io_errors_end_the_iteration() {
    struct Failing;
    impl io::Read for Failing {
        fn read(&mut self, _: &mut [u8]) -> io::Result<usize> {
            Err(io::Error::other("disk on fire"))
        }
    }
    let mut reader = CandumpReader::new(io::BufReader::new(Failing));
    let e = reader.next().unwrap().unwrap_err();
    assert!(matches!(e.kind, CandumpErrorKind::Io(_)));
    assert!(reader.next().is_none());
}

#[test]
fn writer_rejects_bad_interface_names() {
    let f = CanFrame::new_classic(1, false, &[]).unwrap();
    let mut w = CandumpWriter::new(Vec::new());
    assert!(w.write_frame(0, "", &f, None).is_err());
    assert!(w.write_frame(0, "can 0", &f, None).is_err());
    w.write_frame(0, "can0", &f, None).unwrap();
    assert_eq!(w.into_inner(), b"(0.000000) can0 001#\n");
}

/// Common-shape lines of both id widths and every data length, as the fast reader sees them.
fn common_lines() -> Vec<String> {
    let mut out = Vec::new();
    for (iface, id) in [
        ("can0", "152"),
        ("can1", "18FF11A0"),
        ("vcan0", "7FF"),
        ("can1", "00000000"),
    ] {
        for n in 0..=8 {
            let data: String = (0..n).map(|k| format!("{:02X}", 0x1F * k + 3)).collect();
            out.push(format!("(1700000123.045678) {iface} {id}#{data}"));
        }
    }
    out.push("(0000000000.000000) can0 000#".to_string());
    out.push("(9999999999.999999) can0 7ab#deadbeefcafe0102".to_string());
    out
}

/// The fast reader against the general parser: on every common shape and on every change of
/// one byte of it to any value, a line the fast reader takes is the general parser's reading
/// of it, byte for byte of the line up to its newline; and it does take the unchanged lines.
#[test]
fn the_fast_reader_reads_as_the_general_parser_or_not_at_all() {
    let names = ["can0", "can1", "vcan0"];
    let quick: Vec<fast::QuickName> = names
        .iter()
        .enumerate()
        .filter_map(|(i, n)| fast::QuickName::new(n.as_bytes(), InterfaceId(i as u16)))
        .collect();
    assert_eq!(quick.len(), 3);
    let mut taken = 0usize;
    let mut left = 0usize;
    for base in common_lines() {
        let mut buf = base.clone().into_bytes();
        buf.extend_from_slice(b"\n(1.0) can0 123#00\n");
        let mut last = fast::LastSeconds::default();
        let mut rec = LogRecord {
            timestamp_us: 0,
            interface: InterfaceId(0),
            frame: CanFrame::empty(),
            direction: None,
        };
        let whole = fast::record(&buf, MAX_LINE_LEN, &quick, &mut last, &mut rec);
        assert!(whole.is_some(), "{base:?} not taken");
        // A limit below the line's length sends it to the general reader.
        assert!(fast::record(&buf, base.len() - 1, &quick, &mut last, &mut rec).is_none());
        assert!(fast::record(&buf, base.len(), &quick, &mut last, &mut rec).is_some());
        for at in 0..=base.len() {
            for b in 0..=255u8 {
                let mut m = buf.clone();
                m[at] = b;
                // Half the time with the seconds of the line before remembered (the common
                // case of a log), half the time afresh.
                if b % 2 == 0 {
                    last = fast::LastSeconds::default();
                }
                let Some(used) = fast::record(&m, MAX_LINE_LEN, &quick, &mut last, &mut rec) else {
                    left += 1;
                    continue;
                };
                taken += 1;
                let line = &m[..used - 1];
                assert_eq!(m[used - 1], b'\n');
                assert!(!line.contains(&b'\n'));
                let p = parse_line(line).unwrap_or_else(|e| {
                    panic!(
                        "{:?}: fast took it, general: {e}",
                        String::from_utf8_lossy(line)
                    )
                });
                assert_eq!(p.timestamp_us, rec.timestamp_us, "{p:?}");
                assert_eq!(p.interface, names[usize::from(rec.interface.0)]);
                assert_eq!(p.frame, rec.frame);
                assert_eq!(p.frame.data(), rec.frame.data());
                assert_eq!(p.frame.is_extended(), rec.frame.is_extended());
                assert_eq!(p.direction, rec.direction);
            }
        }
    }
    // Most one-byte changes leave another common line (a digit for a digit); many do not.
    assert!(taken > 10_000 && left > 100_000, "{taken} {left}");
}

/// A reader without the fast path: lines, the general parser, interning in order of first
/// sight; what `CandumpReader` gave before it had one.
fn general_records(
    input: &[u8],
    cap: usize,
    max_len: usize,
) -> Vec<Result<(u64, String, String), String>> {
    let mut lines = LineReader::with_max_len(io::BufReader::with_capacity(cap, input), max_len);
    let mut names: Vec<String> = Vec::new();
    let mut out = Vec::new();
    while let Some(l) = lines.next_line() {
        let (no, line) = match l {
            Ok(l) => l,
            Err(e) => {
                out.push(Err(e.to_string()));
                continue;
            }
        };
        if parse::trim(line).is_empty() {
            continue;
        }
        match parse_line(line) {
            Ok(p) => {
                if !names.iter().any(|n| n == p.interface) {
                    names.push(p.interface.to_string());
                }
                let frame = format!("{:?} {:?} {:?}", p.frame, p.frame.data(), p.direction);
                out.push(Ok((
                    no,
                    format!("{} {}", p.timestamp_us, p.interface),
                    frame,
                )));
            }
            Err(kind) => out.push(Err(CandumpError { line: no, kind }.to_string())),
        }
    }
    out
}

/// The reader with its fast path gives what the general reader gives, record for record and
/// error for error, on logs mixing common lines with odd ones (every kind of frame, blanks,
/// carriage returns, bad lines, long lines, new interfaces), read through buffers of several
/// sizes (lines straddling a refill) and several length limits.
#[test]
fn the_reader_with_its_fast_path_reads_as_the_general_reader() {
    let odd = [
        "bad",
        "",
        "   ",
        "(1.0) can0 123#00",
        "(1700000000.5) can0 123#00",
        "(1700000000.000000) can0 123#00\r",
        "(1700000000.000000)  can0 123#00",
        "(1700000000.000000) can0\t123#00",
        "(1700000000.000000) can0 123#00 R",
        "(1700000000.000000) can0 123#00 T",
        "(1700000000.000000) can0 123#00 X",
        "(1700000000.000000) can0 123##1001122",
        "(1700000000.000000) can0 123#R",
        "(1700000000.000000) can0 123#R8_F",
        "(1700000000.000000) can0 20000080#0000000000000000",
        "(1700000000.000000) can0 C0000080#00",
        "(1700000000.000000) can0 123#1122334455667788_C",
        "(1700000000.000000) can0 123#001122334455667788",
        "(1700000000.000000) can0 123#0",
        "(1700000000.000000) can0 1234#00",
        "(1700000000.000000) can0 800#00",
        "(1700000000.000000) can0 3FFFFFFF#00",
        "(1700000000.000000) can0 12#00",
        "(1700000000.000000) can0 123#de.ad",
        "(1700000000.000000) can9 123#00",
        "(1700000000.000000) averylonginterfacename 123#00",
        "(1700000000.000000) can0 123#ZZ",
        "(17000000000.000000) can0 123#00",
        "(170000000.000000) can0 123#00",
        "(1700000000.0000001) can0 123#00",
        "(1700000000.00000) can0 123#00",
        "(99999999999999999999.5) can0 123#",
    ];
    let common = common_lines();
    // The project's seeded generator (SplitMix64), as every test's random payloads.
    let mut rng = crate::numeric::rng::Rng::new(0x2545_F491_4F6C_DD1Du64);
    let mut next = move || rng.next_u64();
    for round in 0..40 {
        let mut input = Vec::new();
        for _ in 0..300 {
            let r = next();
            if r % 3 == 0 {
                input.extend_from_slice(odd[(r >> 8) as usize % odd.len()].as_bytes());
            } else {
                input.extend_from_slice(common[(r >> 8) as usize % common.len()].as_bytes());
            }
            if r % 97 == 0 {
                input.extend_from_slice(&vec![b'7'; 5000]);
            }
            input.push(b'\n');
        }
        if round % 2 == 0 {
            input.pop();
        }
        for (cap, max_len) in [
            (1 << 16, MAX_LINE_LEN),
            (7, MAX_LINE_LEN),
            (61, 50),
            (4096, 40),
        ] {
            let want = general_records(&input, cap, max_len);
            let reader = CandumpReader::with_max_line_len(
                io::BufReader::with_capacity(cap, &input[..]),
                max_len,
            );
            let mut got = Vec::new();
            let mut reader = reader;
            while let Some(r) = reader.read_record() {
                got.push(match r {
                    Ok(rec) => {
                        let name = reader
                            .interface_name(rec.interface)
                            .unwrap_or("?")
                            .to_string();
                        let frame =
                            format!("{:?} {:?} {:?}", rec.frame, rec.frame.data(), rec.direction);
                        Ok((
                            reader.line_number(),
                            format!("{} {name}", rec.timestamp_us),
                            frame,
                        ))
                    }
                    Err(e) => Err(e.to_string()),
                });
            }
            assert_eq!(got, want, "round {round}, buffer {cap}, limit {max_len}");
        }
    }
}
