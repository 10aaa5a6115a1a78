//! Event markers: the engineer presses `m` when something happens on the road ("A/C on",
//! "trailer hooked up"), and a line with the wall-clock time and the stream time lands in a CSV
//! next to the log, so the moment can be found again in the recording and in a diagnosis.

use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// Header of the marker file (fixed: a spreadsheet or a script reads it).
pub const MARKER_HEADER: &str = "wall_clock_utc,unix_time_s,stream_time_s,mark";

/// Marker file for the socket, in the working directory (the daemon's log lives elsewhere).
pub const SOCKET_MARKERS: &str = "fueltwin-markers.csv";

/// Where markers of a replayed file go: beside it, `<file>.markers.csv`.
pub fn replay_markers_path(file: &Path) -> PathBuf {
    let mut s = file.as_os_str().to_owned();
    s.push(".markers.csv");
    PathBuf::from(s)
}

/// An append-only marker file.
#[derive(Debug, Clone)]
pub struct MarkerLog {
    path: PathBuf,
    count: usize,
}

impl MarkerLog {
    /// A log appending to `path`; nothing is written until the first mark.
    pub fn new(path: PathBuf) -> Self {
        MarkerLog { path, count: 0 }
    }

    /// The file marks go to.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Marks made in this session.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Appends one mark (the header first, if the file is new or empty) and returns its line.
    /// Marks are numbered on from those already in the file, so a second session's marks do
    /// not repeat the first one's numbers.
    pub fn mark(
        &mut self,
        wall: SystemTime,
        stream_time_s: Option<f64>,
    ) -> std::io::Result<String> {
        let existing = match std::fs::read_to_string(&self.path) {
            Ok(s) => s,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(e) => return Err(e),
        };
        let before = existing
            .lines()
            .skip(1)
            .filter(|l| !l.trim().is_empty())
            .count();
        let mut f = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.path)?;
        if existing.is_empty() {
            writeln!(f, "{MARKER_HEADER}")?;
        }
        let line = marker_line(wall, stream_time_s, before + 1);
        writeln!(f, "{line}")?;
        f.flush()?;
        self.count += 1;
        Ok(line)
    }
}

/// One marker line: ISO 8601 UTC wall clock, Unix time, stream time (empty before the first
/// estimate), and the mark's number.
pub fn marker_line(wall: SystemTime, stream_time_s: Option<f64>, n: usize) -> String {
    let unix = wall
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64());
    format!(
        "{},{unix:.3},{},{n}",
        iso8601_utc(wall),
        stream_time_s.map_or(String::new(), |t| format!("{t:.2}"))
    )
}

/// `YYYY-MM-DDTHH:MM:SS.mmmZ` for a system time (before 1970 reads as the epoch): readable
/// without pulling in a date library.
pub fn iso8601_utc(t: SystemTime) -> String {
    let d = t.duration_since(UNIX_EPOCH).unwrap_or_default();
    let secs = d.as_secs();
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let (y, m, day) = civil_from_days(days);
    format!(
        "{y:04}-{m:02}-{day:02}T{:02}:{:02}:{:02}.{:03}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60,
        d.subsec_millis()
    )
}

/// Days since 1970-01-01 to a proleptic Gregorian date (H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, day)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn dates() {
        let at = |s: u64, ms: u64| UNIX_EPOCH + Duration::from_millis(s * 1000 + ms);
        assert_eq!(iso8601_utc(at(0, 0)), "1970-01-01T00:00:00.000Z");
        assert_eq!(iso8601_utc(at(951_782_400, 5)), "2000-02-29T00:00:00.005Z");
        assert_eq!(
            iso8601_utc(at(1_709_251_199, 999)),
            "2024-02-29T23:59:59.999Z"
        );
        assert_eq!(
            iso8601_utc(at(4_102_444_800, 0)),
            "2100-01-01T00:00:00.000Z"
        );
    }

    #[test]
    fn marks_append_with_one_header() {
        let dir = std::env::temp_dir().join(format!("fueltwin-markers-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let trip = dir.join("trip.csv");
        let path = replay_markers_path(&trip);
        assert_eq!(path, dir.join("trip.csv.markers.csv"));
        let _ = std::fs::remove_file(&path);
        let t = UNIX_EPOCH + Duration::from_millis(1_700_000_000_250);
        let mut log = MarkerLog::new(path.clone());
        log.mark(t, Some(12.34)).unwrap();
        log.mark(t, None).unwrap();
        let mut again = MarkerLog::new(path.clone());
        again.mark(t, Some(99.0)).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            text,
            "wall_clock_utc,unix_time_s,stream_time_s,mark\n\
             2023-11-14T22:13:20.250Z,1700000000.250,12.34,1\n\
             2023-11-14T22:13:20.250Z,1700000000.250,,2\n\
             2023-11-14T22:13:20.250Z,1700000000.250,99.00,3\n"
        );
        assert_eq!(log.count(), 2);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
