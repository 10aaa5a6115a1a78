//! A streamed replay on two threads: the reading half (rows, filters, resampler) on a thread
//! of its own, the stepping half (estimator, summary, sink) on the caller's, the ticks handed
//! over in batches through a bounded queue.
//!
//! Why: the step is about 60 % of a replay's CPU time and reading the file about 35 %; one
//! trip on a machine with a core to spare waited for both in turn. The stepping thread gets
//! the same ticks in the same order as [`super::halves::Reader::piece`] hands them on
//! one thread, so the records, summary, warnings and errors are the same (tested in
//! `incremental`). The queue holds at most [`QUEUED`] batches, so a slow sink (a stream file
//! on a slow card) holds the reader back instead of letting the ticks pile up in memory; the
//! batches go back to the reader to be refilled, so their pages are touched once.

use super::halves::{Reader, Stepper, TickOut};
use super::handoff::Handoff;
use crate::signals::trace::{ChannelSample, Resampler};
use crate::signals::{Channel, Trace, CHANNEL_COUNT};
use crate::stream::StreamRecord;

/// Ticks in a batch: one hand-over per 51 s of a 10 Hz trip; a batch of two channels is
/// about 37 kB (72 bytes a tick), which stays in the cache.
const BATCH: usize = 512;

/// Batches queued for the stepping thread before the reader sleeps (until half are taken):
/// more ticks than a piece of [`super::incremental`]'s rows makes, so that the stepping
/// thread has work while the reader reads the next piece.
const QUEUED: usize = 16;

/// Rows of the first piece read: a tenth of the usual, so that stepping starts sooner.
const FIRST_ROWS: usize = 400;

/// Ticks as the reading thread hands them over: their times and, for each, the samples of
/// the channels read then ([`Resampler::advance_samples`]).
struct Batch {
    /// The channels read at these ticks, in the order of each tick's samples.
    channels: Vec<Channel>,
    /// Each tick's time (s).
    times_s: Vec<f64>,
    /// `channels.len()` samples a tick, tick after tick.
    samples: Vec<ChannelSample>,
}

impl Batch {
    /// An empty batch with room for [`BATCH`] ticks of `channels` channels.
    fn with_room(channels: usize) -> Self {
        Batch {
            channels: Vec::with_capacity(CHANNEL_COUNT),
            times_s: Vec::with_capacity(BATCH),
            samples: Vec::with_capacity(BATCH * channels),
        }
    }
}

/// Runs `reader` to the end of its file on a new thread while `stepper` steps every tick it
/// makes on this one; gives the reader back for its final checks. Where no thread can be
/// started, the file is read on this thread as [`Reader::piece`] reads it alone.
pub(super) fn read_beside<'m, F: FnMut(&StreamRecord)>(
    reader: Reader<'m>,
    chunk_rows: usize,
    stepper: &mut Stepper<F>,
) -> Reader<'m> {
    let queue = Handoff::<Batch>::new(QUEUED);
    let (give, given) = std::sync::mpsc::sync_channel::<Reader<'m>>(1);
    std::thread::scope(|s| {
        let queue = &queue;
        let spawned = std::thread::Builder::new()
            .name("fueltwin-read".into())
            .spawn_scoped(s, move || {
                // The queue closes however this thread ends, so the stepping thread stops
                // waiting for batches.
                let _closes = OnDrop(|| queue.close());
                let mut reader = given.recv().ok()?;
                let mut out = Batches {
                    batch: Batch::with_room(2),
                    queue,
                    gone: false,
                };
                // A short first piece: the stepping thread waits for it with nothing to do.
                let mut more = reader.piece(chunk_rows.min(FIRST_ROWS), &mut out);
                while more && !out.gone {
                    more = reader.piece(chunk_rows, &mut out);
                }
                out.send();
                Some(reader)
            });
        let alone = |mut reader: Reader<'m>, stepper: &mut Stepper<F>| {
            while reader.piece(chunk_rows, stepper) {}
            reader
        };
        let Ok(handle) = spawned else {
            return alone(reader, stepper);
        };
        if let Err(back) = give.send(reader) {
            // The thread ended before taking it (it cannot, short of a panic): read here.
            return alone(back.0, stepper);
        }
        {
            // Should the stepping unwind, the reader stops instead of waiting for room.
            let _hangs_up = OnDrop(|| queue.hang_up());
            let mut done = None;
            while let Some(mut b) = queue.recv(done.take()) {
                stepper.take(&b.channels, &b.times_s, &b.samples);
                b.times_s.clear();
                b.samples.clear();
                done = Some(b);
            }
        }
        match handle.join() {
            Ok(Some(reader)) => reader,
            Ok(None) => unreachable!("the reader was handed over before the loop"),
            Err(panic) => std::panic::resume_unwind(panic),
        }
    })
}

/// Runs its closure when dropped, on the way out of a scope however it is left.
struct OnDrop<F: FnMut()>(F);

impl<F: FnMut()> Drop for OnDrop<F> {
    fn drop(&mut self) {
        (self.0)()
    }
}

/// The reading thread's side of the queue: ticks gathered into a batch, sent when full or
/// when the channels read change.
struct Batches<'q> {
    /// The batch being filled.
    batch: Batch,
    /// The queue to the stepping thread.
    queue: &'q Handoff<Batch>,
    /// The stepping thread has stopped taking batches (it unwound): reading stops.
    gone: bool,
}

impl Batches<'_> {
    /// Sends the batch (if any tick is in it) and takes an emptied one, or a new one.
    fn send(&mut self) {
        if self.batch.times_s.is_empty() || self.gone {
            return;
        }
        let n = self.batch.channels.len();
        let none = Batch {
            channels: Vec::new(),
            times_s: Vec::new(),
            samples: Vec::new(),
        };
        let full = std::mem::replace(&mut self.batch, none);
        match self.queue.send(full) {
            // The next tick sets the batch's channels (a spare one's may be older ones).
            Ok(spare) => self.batch = spare.unwrap_or_else(|| Batch::with_room(n)),
            Err(_) => self.gone = true,
        }
    }
}

impl TickOut for Batches<'_> {
    #[inline]
    fn tick(&mut self, r: &mut Resampler, trace: &Trace) -> bool {
        if self.batch.channels != r.active() {
            self.send();
            self.batch.channels.clear();
            self.batch.channels.extend_from_slice(r.active());
        }
        let Some(time_s) = r.advance_samples(trace, &mut self.batch.samples) else {
            return false;
        };
        self.batch.times_s.push(time_s);
        if self.batch.times_s.len() == BATCH {
            self.send();
        }
        true
    }
}
