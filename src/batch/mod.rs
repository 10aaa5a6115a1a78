//! Many trips at once: the inputs a command is given (files, folders of trips, glob patterns)
//! as the list of files, and the trips run in parallel on a rayon pool with their results
//! handed back in the order of that list, so that `-j 8` writes byte for byte what `-j 1`
//! writes. Nothing here prints: the commands say what happened, in input order.

pub mod trip;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use rayon::iter::{ParallelBridge, ParallelIterator};

use crate::exit;

/// The extensions of trip files found in a folder: CSV (`.csv`, `.txt`) and candump logs
/// (`.log`), as replay reads them by extension.
pub const TRIP_EXTENSIONS: [&str; 3] = ["csv", "txt", "log"];

/// Whether an argument is a glob pattern (has `*`, `?` or `[`) rather than a path.
fn is_pattern(arg: &str) -> bool {
    arg.contains(['*', '?', '['])
}

/// The trip files of a folder: its files (not sub-folders, not hidden ones) with a trip
/// extension, sorted by name so every run takes them in the same order.
fn folder_files(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let rd = std::fs::read_dir(dir)
        .map_err(|e| exit::io(format!("cannot read the folder {}: {e}", dir.display())))?;
    let mut out = Vec::new();
    for entry in rd {
        let entry = entry
            .map_err(|e| exit::io(format!("cannot read the folder {}: {e}", dir.display())))?;
        let p = entry.path();
        let hidden = p
            .file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with('.'));
        let ext = p
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        if !hidden && p.is_file() && TRIP_EXTENSIONS.contains(&ext.as_str()) {
            out.push(p);
        }
    }
    out.sort();
    if out.is_empty() {
        return Err(exit::data(format!(
            "the folder {} holds no trip file (.csv, .txt or .log)",
            dir.display()
        )));
    }
    Ok(out)
}

/// The files that `args` name, in order: a file as it is (`-` too), a folder as its trip files
/// (sorted), a glob pattern (`trips/*.csv`, `logs/**/*.log`, quoted so the shell leaves it) as
/// the files it matches (sorted; hidden ones only when the pattern names the dot). A folder without trip files or a pattern that matches no file
/// is an error naming it (exit 3 and 4), a malformed pattern a usage error (exit 2).
pub fn expand_inputs(args: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for a in args {
        let text = a.to_string_lossy();
        if a.is_dir() {
            out.extend(folder_files(a)?);
        } else if !a.exists() && is_pattern(&text) {
            // As a shell: `*` does not match a hidden file's leading dot.
            let opts = glob::MatchOptions {
                require_literal_leading_dot: true,
                ..Default::default()
            };
            let paths = glob::glob_with(&text, opts)
                .map_err(|e| exit::usage(format!("the pattern `{text}`: {e}")))?;
            let mut found = Vec::new();
            for p in paths {
                let p = p.map_err(|e| exit::io(format!("the pattern `{text}`: {e}")))?;
                if p.is_file() {
                    found.push(p);
                }
            }
            found.sort();
            if found.is_empty() {
                return Err(exit::io(format!("the pattern `{text}` matches no file")));
            }
            out.extend(found);
        } else {
            out.push(a.clone());
        }
    }
    Ok(out)
}

/// The number of parallel trips for `-j N`: `N`, or without it the cores available (at least
/// one). `-j 0` is a usage error.
pub fn jobs(j: Option<usize>) -> anyhow::Result<usize> {
    match j {
        Some(0) => Err(exit::usage(
            "-j 0: give the number of trips to run at once, 1 or more",
        )),
        Some(n) => Ok(n),
        None => Ok(std::thread::available_parallelism().map_or(1, |n| n.get())),
    }
}

/// Runs `work(i)` for every `i` in `0..n` on a pool of `jobs` threads and hands each result to
/// `emit(i, result)` on the calling thread in the order of `i`, whatever order they finish in;
/// `arrived(i)` is called on the calling thread as each one finishes (for a progress line).
/// Work is taken in the order of `i`, so at most about `jobs` results wait for an earlier one.
/// An error from `emit` stops the run: work not yet started is skipped, and the error returned.
/// With one job or one item the work runs on the calling thread, one after another.
pub fn run_ordered<T: Send>(
    jobs: usize,
    n: usize,
    work: impl Fn(usize) -> T + Sync,
    mut arrived: impl FnMut(usize),
    mut emit: impl FnMut(usize, T) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    if jobs <= 1 || n <= 1 {
        // One at a time: on the calling thread, in order, without a pool. Starting two worker
        // threads and a feeder for one trip cost a whole replay about 1 % of its CPU time.
        for i in 0..n {
            let r = work(i);
            arrived(i);
            emit(i, r)?;
        }
        return Ok(());
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .thread_name(|i| format!("fueltwin-trip-{i}"))
        .build()
        .map_err(|e| anyhow::anyhow!("cannot start {jobs} worker threads: {e}"))?;
    let stop = AtomicBool::new(false);
    let (tx, rx) = std::sync::mpsc::channel::<(usize, T)>();
    std::thread::scope(|s| {
        let (work, stop) = (&work, &stop);
        s.spawn(move || {
            pool.install(|| {
                (0..n).par_bridge().for_each_with(tx, |tx, i| {
                    if !stop.load(Ordering::Relaxed) {
                        // The receiver is gone only after an error; then nothing is wanted.
                        let _ = tx.send((i, work(i)));
                    }
                })
            })
        });
        let mut waiting: std::collections::BTreeMap<usize, T> = Default::default();
        let mut next = 0;
        for (i, r) in rx.iter() {
            arrived(i);
            waiting.insert(i, r);
            while let Some(r) = waiting.remove(&next) {
                if let Err(e) = emit(next, r) {
                    stop.store(true, Ordering::Relaxed);
                    return Err(e);
                }
                next += 1;
            }
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_in_order_whatever_finishes_first() {
        for jobs in [1, 2, 4] {
            let mut got = Vec::new();
            let mut seen = 0;
            run_ordered(
                jobs,
                40,
                |i| {
                    // Later items finish first.
                    std::thread::sleep(std::time::Duration::from_micros(((40 - i) * 50) as u64));
                    i * i
                },
                |_| seen += 1,
                |i, r| {
                    got.push((i, r));
                    Ok(())
                },
            )
            .unwrap();
            assert_eq!(seen, 40);
            assert_eq!(got, (0..40).map(|i| (i, i * i)).collect::<Vec<_>>());
        }
    }

    #[test]
    fn an_error_while_emitting_stops_the_run() {
        // One job runs on the calling thread without a pool; two on the pool.
        for jobs in [1, 2] {
            let mut emitted = 0;
            let e = run_ordered(
                jobs,
                1000,
                |i| i,
                |_| {},
                |i, _| {
                    emitted += 1;
                    if i == 3 {
                        anyhow::bail!("disk full")
                    }
                    Ok(())
                },
            )
            .unwrap_err();
            assert_eq!(e.to_string(), "disk full");
            assert_eq!(emitted, 4);
        }
    }

    #[test]
    fn folders_and_patterns_expand_sorted_and_empty_ones_are_named() {
        let dir = std::env::temp_dir().join(format!("fueltwin-batch-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        for f in ["b.csv", "a.log", ".hidden.csv", "notes.md", "sub/c.csv"] {
            std::fs::write(dir.join(f), "x").unwrap();
        }
        let got = expand_inputs(std::slice::from_ref(&dir)).unwrap();
        assert_eq!(got, [dir.join("a.log"), dir.join("b.csv")]);
        let pat = dir.join("**").join("*.csv");
        let got = expand_inputs(&[pat]).unwrap();
        assert_eq!(got, [dir.join("b.csv"), dir.join("sub/c.csv")]);
        let e = expand_inputs(&[dir.join("*.parquet")]).unwrap_err();
        assert_eq!(exit::code_of(&e), 4);
        assert!(e.to_string().contains("matches no file"), "{e}");
        std::fs::create_dir_all(dir.join("empty")).unwrap();
        let e = expand_inputs(&[dir.join("empty")]).unwrap_err();
        assert_eq!(exit::code_of(&e), 3);
        assert!(e.to_string().contains("empty"), "{e}");
        let plain = PathBuf::from("no/such/file.csv");
        assert_eq!(
            expand_inputs(std::slice::from_ref(&plain)).unwrap(),
            [plain]
        );
        assert_eq!(jobs(Some(3)).unwrap(), 3);
        assert_eq!(exit::code_of(&jobs(Some(0)).unwrap_err()), 2);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
