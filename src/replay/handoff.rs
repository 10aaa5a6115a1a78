//! A bounded queue from one thread to another that wakes each side rarely: a sender that
//! finds the queue full sleeps until it has drained to half, and the receiver's emptied
//! items go back to the sender to be filled again.
//!
//! Why: a replay's reading thread ([`super::pipeline`]) is quicker than its stepping thread,
//! so it meets a full queue at nearly every batch. Through `std::sync::mpsc`'s bounded
//! channel each batch then cost a sleep and a wake-up (and the channel's spinning before
//! it), about 180 context switches a replay of 137,000 steps, paid partly on the stepping
//! thread, which sets the pace. Waking the sender only at half leaves it a few dozen.

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex, MutexGuard};

/// The queue, shared by reference between the two threads (a scoped thread borrows it).
pub(super) struct Handoff<T> {
    /// Everything the two sides change, under one lock (held only to push, pop or flag).
    state: Mutex<State<T>>,
    /// Signalled when an item arrives or the sender closes, while the receiver sleeps.
    ready: Condvar,
    /// Signalled when the queue has drained to half or the receiver has hung up, while the
    /// sender sleeps.
    room: Condvar,
    /// Items queued at most; the sender sleeps at this and wakes at half.
    capacity: usize,
}

/// What the two sides share.
struct State<T> {
    /// Items sent and not yet received, oldest first.
    queue: VecDeque<T>,
    /// Items the receiver is done with, for the sender to fill again.
    spare: Vec<T>,
    /// The sender sends no more.
    closed: bool,
    /// The receiver takes no more.
    hung_up: bool,
    /// The sender waits for room: the receiver wakes it at half.
    sender_sleeps: bool,
    /// The receiver waits for an item: the sender wakes it with the next one.
    receiver_sleeps: bool,
}

impl<T> Handoff<T> {
    /// An empty queue of at most `capacity` items (at least 2).
    pub fn new(capacity: usize) -> Self {
        Handoff {
            state: Mutex::new(State {
                queue: VecDeque::with_capacity(capacity),
                spare: Vec::new(),
                closed: false,
                hung_up: false,
                sender_sleeps: false,
                receiver_sleeps: false,
            }),
            ready: Condvar::new(),
            room: Condvar::new(),
            capacity: capacity.max(2),
        }
    }

    /// The state, also after a panic of the other side while it held the lock (every
    /// change under the lock is a single assignment or push, so the state is whole).
    fn lock(&self) -> MutexGuard<'_, State<T>> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Queues `item`, sleeping first while the queue is full until it has drained to half;
    /// gives an item the receiver is done with, if any, to be filled again. `Err` with the
    /// item when the receiver has hung up.
    pub fn send(&self, item: T) -> Result<Option<T>, T> {
        let mut s = self.lock();
        if s.queue.len() >= self.capacity && !s.hung_up {
            s.sender_sleeps = true;
            while s.queue.len() > self.capacity / 2 && !s.hung_up {
                s = self.room.wait(s).unwrap_or_else(|e| e.into_inner());
            }
            s.sender_sleeps = false;
        }
        if s.hung_up {
            return Err(item);
        }
        s.queue.push_back(item);
        if s.receiver_sleeps {
            self.ready.notify_one();
        }
        Ok(s.spare.pop())
    }

    /// The sender sends no more: the receiver gets what is queued, then `None`.
    pub fn close(&self) {
        let mut s = self.lock();
        s.closed = true;
        if s.receiver_sleeps {
            self.ready.notify_one();
        }
    }

    /// The next item, sleeping until one comes; `None` once the sender has closed and the
    /// queue is empty. `done`, an item the receiver has finished with, goes back first.
    pub fn recv(&self, done: Option<T>) -> Option<T> {
        let mut s = self.lock();
        s.spare.extend(done);
        loop {
            if let Some(item) = s.queue.pop_front() {
                if s.sender_sleeps && s.queue.len() <= self.capacity / 2 {
                    self.room.notify_one();
                }
                return Some(item);
            }
            if s.closed {
                return None;
            }
            s.receiver_sleeps = true;
            s = self.ready.wait(s).unwrap_or_else(|e| e.into_inner());
            s.receiver_sleeps = false;
        }
    }

    /// The receiver takes no more (it is unwinding): a sleeping sender wakes, and every
    /// later send fails.
    pub fn hang_up(&self) {
        let mut s = self.lock();
        s.hung_up = true;
        self.room.notify_one();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every item arrives once, in order, through a queue much smaller than the stream, with
    /// the receiver's items going back to the sender; a hang-up stops the sender.
    #[test]
    fn items_arrive_in_order_and_a_hang_up_stops_the_sender() {
        let q = Handoff::<Vec<u32>>::new(4);
        let got = std::thread::scope(|s| {
            s.spawn(|| {
                let mut reused = 0;
                for i in 0..1000u32 {
                    let mut v = Vec::new();
                    v.push(i);
                    if let Ok(Some(_)) = q.send(v) {
                        reused += 1;
                    }
                }
                q.close();
                assert!(reused > 0, "no item came back to be filled again");
            });
            let mut got = Vec::new();
            let mut done = None;
            while let Some(v) = q.recv(done.take()) {
                got.extend_from_slice(&v);
                done = Some(v);
            }
            got
        });
        assert_eq!(got, (0..1000).collect::<Vec<_>>());

        let q = Handoff::<u32>::new(2);
        std::thread::scope(|s| {
            let sender = s.spawn(|| {
                let mut sent = 0;
                while q.send(sent).is_ok() {
                    sent += 1;
                }
                sent
            });
            assert_eq!(q.recv(None), Some(0));
            q.hang_up();
            let sent = sender.join().unwrap();
            assert!(sent >= 1, "the sender stopped at {sent}");
        });
    }
}
