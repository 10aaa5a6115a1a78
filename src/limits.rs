//! Size limits for files that are read whole into memory (DBC files, TOML configuration,
//! vehicle files, column maps, the saved thermal state, speed traces).
//!
//! Streaming readers (candump logs, CSV data) bound the length of a line instead and never
//! hold a whole file; the loaders here parse text that must be complete before it means
//! anything, so they read at most a fixed number of bytes and refuse a file that is longer.
//! A limit far above any real file keeps a mistaken path (a log, a disk image, `/dev/zero`)
//! or a hostile file from exhausting memory before the parser sees it.

use std::io::Read;
use std::path::Path;

/// Largest DBC file read (16 MiB): real databases are a few hundred KiB; the largest public
/// ones are a few MiB.
pub const MAX_DBC_BYTES: u64 = 16 << 20;
/// Largest TOML file read (1 MiB): vehicle files, column maps, the daemon configuration and
/// the saved thermal state are a few KiB.
pub const MAX_TOML_BYTES: u64 = 1 << 20;
/// Largest speed-trace CSV read whole (32 MiB): a 1 Hz trace of a day is about 2 MiB.
pub const MAX_CYCLE_BYTES: u64 = 32 << 20;

/// Longest time span of a recorded trace or a drive cycle (s): 31 days. The estimator steps
/// every 100 ms through the whole span, so a file whose times are in the wrong unit (µs read as
/// s) or carry one absurd value would otherwise run for years; a month of logging is about
/// 27 million steps, seconds of work.
pub const MAX_SPAN_S: f64 = 31.0 * 86_400.0;

/// `Err` with a message naming `what` when times from `first_s` to `last_s` span more than
/// [`MAX_SPAN_S`].
pub fn check_span(what: &str, first_s: f64, last_s: f64) -> Result<(), String> {
    let span = last_s - first_s;
    if span.is_finite() && span <= MAX_SPAN_S {
        return Ok(());
    }
    Err(format!(
        "{what}: the times run from {first_s} s to {last_s} s ({:.3e} s), longer than the {} days accepted; is the time column in seconds, and is there a stray value in it?",
        span,
        MAX_SPAN_S / 86_400.0
    ))
}

/// Reads at most `max` bytes of `path`; a longer file is an error of kind
/// [`std::io::ErrorKind::InvalidData`] that gives the limit and what to do, so that callers
/// that already name the file in their message need add nothing.
///
/// The limit is checked on the bytes actually read, not only on the file's reported size, so
/// that devices and pipes (whose size reads as 0) are bounded too. `what` names the kind of
/// file ("DBC file", "vehicle file") in the message.
pub fn read_capped(path: &Path, max: u64, what: &str) -> std::io::Result<Vec<u8>> {
    let file = std::fs::File::open(path)?;
    let too_big = || {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "larger than the {} limit for a {what}; is this the right file? (split it or trim it if it is)",
                human_bytes(max)
            ),
        )
    };
    // Refuse an oversized regular file before reading any of it.
    if file.metadata().is_ok_and(|m| m.is_file() && m.len() > max) {
        return Err(too_big());
    }
    let mut bytes = Vec::new();
    file.take(max + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max {
        return Err(too_big());
    }
    Ok(bytes)
}

/// [`read_capped`] for UTF-8 text; text that is not UTF-8 is an
/// [`std::io::ErrorKind::InvalidData`] error, as with [`std::fs::read_to_string`].
pub fn read_to_string_capped(path: &Path, max: u64, what: &str) -> std::io::Result<String> {
    let bytes = read_capped(path, max, what)?;
    String::from_utf8(bytes).map_err(|e| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "not UTF-8 text (first bad byte at offset {})",
                e.utf8_error().valid_up_to()
            ),
        )
    })
}

/// A byte count as the limits above are written: whole MiB or KiB where exact.
fn human_bytes(n: u64) -> String {
    if n >= 1 << 20 && n.is_multiple_of(1 << 20) {
        format!("{} MiB", n >> 20)
    } else if n >= 1 << 10 && n.is_multiple_of(1 << 10) {
        format!("{} KiB", n >> 10)
    } else {
        format!("{n} bytes")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file one byte over the limit is refused with the limit in the message; one at the
    /// limit is read whole.
    #[test]
    fn limit_is_exact_and_named() {
        let dir = std::env::temp_dir().join(format!("fueltwin-limits-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("f.toml");
        std::fs::write(&p, vec![b'a'; 2048]).unwrap();
        assert_eq!(read_capped(&p, 2048, "test file").unwrap().len(), 2048);
        let e = read_capped(&p, 2047, "test file").unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidData);
        assert!(
            e.to_string().contains("2047 bytes limit for a test file"),
            "{e}"
        );
        let e = read_capped(&p, 1024, "test file").unwrap_err();
        assert!(e.to_string().contains("1 KiB"), "{e}");
        std::fs::write(&p, [0xff, 0xfe]).unwrap();
        let e = read_to_string_capped(&p, 1024, "test file").unwrap_err();
        assert!(e.to_string().contains("not UTF-8"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A device whose size reads as 0 is still cut at the limit.
    #[test]
    fn endless_device_is_bounded() {
        let e = read_capped(Path::new("/dev/zero"), 4096, "test file").unwrap_err();
        assert!(e.to_string().contains("4 KiB"), "{e}");
    }

    #[test]
    fn spans() {
        assert!(check_span("x", 0.0, 86_400.0).is_ok());
        let e = check_span("trip.csv", 0.0, 1e12).unwrap_err();
        assert!(
            e.starts_with("trip.csv: the times run from 0 s to 1000000000000 s"),
            "{e}"
        );
        assert!(check_span("x", 0.0, f64::INFINITY).is_err());
    }
}
