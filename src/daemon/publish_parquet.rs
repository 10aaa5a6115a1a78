//! The estimate stream as rotating Parquet files (`publish.parquet`, beside the CSV log's
//! `publish.csv`): the columns of `replay --out-dir DIR --format parquet`, one file per
//! `daemon.parquet_rotate_s` (default 600 s), `{start}` in the pattern becoming each file's
//! start time, so a fleet's loggers fill a folder that pandas, Polars, DuckDB or Spark read as
//! one table.
//!
//! What a power cut loses: a Parquet file is readable only once its footer is written, when it
//! is closed at rotation or shutdown. A cut loses the whole open file, up to
//! `parquet_rotate_s` of records (the row groups already on the disk are there but no reader
//! opens a file without its footer). The CSV log, synced every `csv_sync_ms / 2`, is the
//! durable record and stays the default; the Parquet log is for the analysis copy. Each closed
//! file is synced (`fdatasync`) before the next one opens, so closed files survive a cut.
//!
//! Runs on a blocking thread fed by a bounded channel, as the CSV log does: a stalled card
//! never stalls the ticker (a record the channel cannot take is counted in `parquet_dropped`).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use tokio::sync::mpsc;

use crate::daemon::health::{inc, DaemonHealth};
use crate::daemon::publish_csv::{expand, fresh_path, open_private};
use crate::daemon::ticker::Published;
use crate::stream_parquet::ParquetStream;

/// The open file.
struct Open {
    path: PathBuf,
    stream: ParquetStream<BufWriter<File>>,
    /// When it must be closed.
    until: Instant,
}

/// The rotating Parquet log.
pub struct ParquetLog {
    /// The path pattern (`{start}` not yet replaced).
    pattern: String,
    rotate_every: Duration,
    open: Option<Open>,
    /// The files closed so far, in order.
    pub closed: Vec<PathBuf>,
}

impl ParquetLog {
    /// A log writing files named by `pattern`, each closed after `rotate_every`. Nothing is
    /// opened until the first record.
    pub fn new(pattern: String, rotate_every: Duration) -> ParquetLog {
        ParquetLog {
            pattern,
            rotate_every,
            open: None,
            closed: Vec::new(),
        }
    }

    /// Opens the next file for a record at Unix time `unix_s` (making the folder; never
    /// overwriting a file an earlier run left: that one goes on as `stem.N.parquet`).
    fn open(&mut self, unix_s: f64, now: Instant) -> anyhow::Result<()> {
        let path = fresh_path(&expand(&self.pattern, unix_s));
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| {
                anyhow::anyhow!("publish.parquet: cannot create {}: {e}", dir.display())
            })?;
        }
        let f = open_private(&path, "publish.parquet")?;
        let stream = ParquetStream::new(BufWriter::with_capacity(1 << 16, f))
            .map_err(|e| anyhow::anyhow!("publish.parquet: {}: {e}", path.display()))?;
        tracing::info!(path = %path.display(), "Parquet log file opened");
        self.open = Some(Open {
            path,
            stream,
            until: now + self.rotate_every,
        });
        Ok(())
    }

    /// Appends one record, opening a file first if none is open.
    pub fn write(&mut self, p: &Published, now: Instant) -> anyhow::Result<()> {
        let unix_s = p.record.unix_time_s.unwrap_or_else(unix_now_s);
        if self.open.is_none() {
            self.open(unix_s, now)?;
        }
        match self.open.as_mut() {
            Some(o) => o
                .stream
                .write(&p.record)
                .map_err(|e| anyhow::anyhow!("publish.parquet: {}: {e}", o.path.display())),
            None => Ok(()),
        }
    }

    /// Closes the open file if it is due at `now` (or `force`): writes its footer and syncs it.
    pub fn close_if_due(&mut self, now: Instant, force: bool) -> anyhow::Result<()> {
        if !self.open.as_ref().is_some_and(|o| force || now >= o.until) {
            return Ok(());
        }
        let Some(o) = self.open.take() else {
            return Ok(());
        };
        let what = |e: &dyn std::fmt::Display| {
            anyhow::anyhow!("publish.parquet: cannot close {}: {e}", o.path.display())
        };
        let mut w = o.stream.finish().map_err(|e| what(&e))?;
        w.flush().map_err(|e| what(&e))?;
        {
            let _one_at_a_time = crate::persist::DURABLE_WRITES
                .lock()
                .unwrap_or_else(|e| e.into_inner());
            w.get_ref().sync_data().map_err(|e| what(&e))?;
        }
        tracing::info!(path = %o.path.display(), "Parquet log file closed");
        self.closed.push(o.path);
        Ok(())
    }

    /// When the open file is due to close.
    fn deadline(&self) -> Option<Instant> {
        self.open.as_ref().map(|o| o.until)
    }

    /// Runs on a blocking thread until the channel closes, then closes the open file.
    pub fn run(mut self, mut rx: mpsc::Receiver<Arc<Published>>, health: Arc<DaemonHealth>) {
        let rt = tokio::runtime::Handle::current();
        let mut failing = false;
        loop {
            let got = match self.deadline() {
                None => Some(rt.block_on(rx.recv())),
                Some(d) => rt
                    .block_on(tokio::time::timeout_at(d.into(), rx.recv()))
                    .ok(),
            };
            let now = Instant::now();
            let r = match got {
                Some(None) => break,
                Some(Some(p)) => self.write(&p, now),
                None => Ok(()),
            }
            .and_then(|()| self.close_if_due(now, false));
            match r {
                Ok(()) => failing = false,
                Err(e) => {
                    inc(&health.parquet_errors);
                    if !failing {
                        failing = true;
                        tracing::error!(error = %e, "cannot write the Parquet log");
                    }
                    // A file that failed is given up: the next record starts a new one.
                    self.open = None;
                }
            }
        }
        if let Err(e) = self.close_if_due(Instant::now(), true) {
            tracing::error!(error = %e, "cannot close the Parquet log");
        }
    }
}

/// The system clock as Unix seconds (a record without its own Unix time names its file so).
pub fn unix_now_s() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

#[cfg(all(test, feature = "parquet"))]
mod tests {
    use super::*;
    use crate::stream::StreamRecord;
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

    fn published(t: f64) -> Published {
        let mut p = crate::daemon::ticker::tests::published_at_15_mps();
        p.record = StreamRecord {
            time_s: t,
            unix_time_s: Some(1_700_000_000.0 + t),
            ..p.record
        };
        p
    }

    /// Three files over a rotation of 1 s fed 2.5 s of records on a made-up clock, each
    /// readable, together holding every record in order.
    #[test]
    fn rotation_closes_readable_files_holding_every_record() {
        let dir = std::env::temp_dir().join(format!("fueltwin-pq-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let pattern = dir.join("est-{start}.parquet").display().to_string();
        let mut log = ParquetLog::new(pattern, Duration::from_secs(1));
        let t0 = Instant::now();
        for i in 0..25 {
            let now = t0 + Duration::from_millis(100 * i);
            log.close_if_due(now, false).unwrap();
            log.write(&published(i as f64 * 0.1), now).unwrap();
        }
        log.close_if_due(t0, true).unwrap();
        assert_eq!(log.closed.len(), 3, "{:?}", log.closed);
        assert!(log.closed[0].ends_with("est-20231114T221320Z.parquet"));
        let mut times = Vec::new();
        for p in &log.closed {
            let f = File::open(p).unwrap();
            for b in ParquetRecordBatchReaderBuilder::try_new(f)
                .unwrap()
                .build()
                .unwrap()
            {
                let b = b.unwrap();
                let c = b
                    .column_by_name("time_s")
                    .unwrap()
                    .as_any()
                    .downcast_ref::<arrow_array::Float64Array>()
                    .unwrap()
                    .clone();
                times.extend(c.values().iter().copied());
            }
        }
        let want: Vec<f64> = (0..25).map(|i| i as f64 * 0.1).collect();
        assert_eq!(times, want);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
