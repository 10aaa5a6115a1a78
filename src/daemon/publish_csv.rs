//! The estimate stream as CSV ([`CsvStream`], the same columns as `replay --out`), flushed
//! after every record so a power cut loses at most one step, and synced at shutdown.
//!
//! Writing a file can stall (a slow SD card), so the writer runs on a blocking thread fed by a
//! bounded channel; it ends when the ticker closes the channel at shutdown, after writing
//! everything the ticker sent, so SIGTERM loses nothing.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::sync::Arc;

use tokio::sync::mpsc;

use crate::daemon::health::{inc, DaemonHealth};
use crate::daemon::ticker::Published;
use crate::stream::CsvStream;

/// The path a CSV pattern names at Unix time `unix_s`: `{start}` becomes
/// `YYYYMMDDTHHMMSSZ`.
pub fn expand(pattern: &str, unix_s: f64) -> PathBuf {
    PathBuf::from(pattern.replace("{start}", &utc_stamp(unix_s)))
}

/// `YYYYMMDDTHHMMSSZ` of a Unix time (civil-from-days, no time-zone database needed).
pub fn utc_stamp(unix_s: f64) -> String {
    let secs = unix_s.max(0.0).floor() as i64;
    let days = secs.div_euclid(86_400);
    let sod = secs.rem_euclid(86_400);
    // Howard Hinnant's civil_from_days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = if m <= 2 { y + 1 } else { y };
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        sod / 3600,
        (sod / 60) % 60,
        sod % 60
    )
}

/// Drops everything up to and including the first newline (the header, when appending to a
/// file that already has one).
struct SkipFirstLine<W> {
    inner: W,
    skipping: bool,
}

impl<W: Write> Write for SkipFirstLine<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.skipping {
            if let Some(p) = buf.iter().position(|&b| b == b'\n') {
                self.skipping = false;
                let rest = &buf[p + 1..];
                if !rest.is_empty() {
                    self.inner.write_all(rest)?;
                }
            }
            return Ok(buf.len());
        }
        self.inner.write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// Flushes after every write that ends a line, so each record reaches the file at once.
struct LineFlush<W> {
    inner: W,
}

impl<W: Write> Write for LineFlush<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.inner.write_all(buf)?;
        if buf.last() == Some(&b'\n') {
            self.inner.flush()?;
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// An open CSV log.
pub struct CsvLog {
    /// Its path.
    pub path: PathBuf,
    stream: CsvStream<LineFlush<SkipFirstLine<BufWriter<File>>>>,
}

impl CsvLog {
    /// Opens (appending; the header only for a new or empty file), making the folder.
    pub fn open(path: PathBuf) -> anyhow::Result<CsvLog> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| {
                anyhow::anyhow!("publish.csv: cannot create {}: {e}", dir.display())
            })?;
        }
        let f = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| anyhow::anyhow!("publish.csv: cannot open {}: {e}", path.display()))?;
        let has_data = f.metadata().map(|m| m.len() > 0).unwrap_or(false);
        let stream = CsvStream::new(LineFlush {
            inner: SkipFirstLine {
                inner: BufWriter::new(f),
                skipping: has_data,
            },
        })
        .map_err(|e| anyhow::anyhow!("publish.csv: cannot write {}: {e}", path.display()))?;
        Ok(CsvLog { path, stream })
    }

    /// Runs on a blocking thread until the channel closes; then flushes and syncs.
    pub fn run(mut self, mut rx: mpsc::Receiver<Arc<Published>>, health: Arc<DaemonHealth>) {
        let mut failing = false;
        while let Some(p) = rx.blocking_recv() {
            let r = self.stream.write(&p.record);
            match r {
                Ok(()) => {
                    if failing {
                        failing = false;
                        tracing::info!(path = %self.path.display(), "CSV log writable again");
                    }
                }
                Err(e) => {
                    inc(&health.csv_errors);
                    if !failing {
                        failing = true;
                        tracing::error!(path = %self.path.display(), error = %e, "cannot write the CSV log");
                    }
                }
            }
        }
        match self.stream.finish() {
            Ok(w) => {
                if let Ok(f) = w.inner.inner.into_inner() {
                    let _ = f.sync_all();
                }
            }
            Err(e) => {
                tracing::error!(path = %self.path.display(), error = %e, "cannot flush the CSV log")
            }
        }
        tracing::info!(path = %self.path.display(), "CSV log closed");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_stamps() {
        assert_eq!(utc_stamp(0.0), "19700101T000000Z");
        assert_eq!(utc_stamp(1_700_000_000.0), "20231114T221320Z");
        assert_eq!(utc_stamp(951_782_400.0), "20000229T000000Z");
    }

    #[test]
    fn skip_first_line() {
        let mut s = SkipFirstLine {
            inner: Vec::new(),
            skipping: true,
        };
        s.write_all(b"head").unwrap();
        s.write_all(b"er\nrow1\n").unwrap();
        s.write_all(b"row2\n").unwrap();
        assert_eq!(s.inner, b"row1\nrow2\n");
    }
}
