//! Clean shutdown: one [`ShutdownTrigger`] and a [`Shutdown`] per task, in the shape of tokio's
//! mini-redis. Every task selects on [`Shutdown::recv`] next to its work, so SIGTERM or SIGINT
//! stops the readers, the ticker and the publishers at their next await point; the publishers
//! then drain what the ticker sent and flush their outputs before the process exits.

use tokio::sync::broadcast;

/// Sends the shutdown to every [`Shutdown`] made from it.
#[derive(Debug, Clone)]
pub struct ShutdownTrigger {
    tx: broadcast::Sender<()>,
}

impl Default for ShutdownTrigger {
    fn default() -> Self {
        Self::new()
    }
}

impl ShutdownTrigger {
    /// A trigger nobody listens to yet.
    pub fn new() -> Self {
        let (tx, _) = broadcast::channel(1);
        ShutdownTrigger { tx }
    }

    /// A listener for one task.
    pub fn subscribe(&self) -> Shutdown {
        Shutdown {
            is_shutdown: false,
            rx: self.tx.subscribe(),
        }
    }

    /// Tells every listener to stop.
    pub fn trigger(&self) {
        // No receivers left is fine: everything has already stopped.
        let _ = self.tx.send(());
    }
}

/// One task's view of the shutdown.
#[derive(Debug)]
pub struct Shutdown {
    is_shutdown: bool,
    rx: broadcast::Receiver<()>,
}

impl Shutdown {
    /// True once the shutdown was received.
    pub fn is_shutdown(&self) -> bool {
        self.is_shutdown
    }

    /// Waits for the shutdown (returns at once if it was already received).
    pub async fn recv(&mut self) {
        if self.is_shutdown {
            return;
        }
        // Closed (the trigger is gone) counts as a shutdown too.
        let _ = self.rx.recv().await;
        self.is_shutdown = true;
    }
}

/// Resolves on SIGTERM (systemd's stop) or SIGINT (Ctrl-C); the signal's name.
pub async fn signal() -> &'static str {
    use tokio::signal::unix::{signal, SignalKind};
    let term = signal(SignalKind::terminate());
    let int = signal(SignalKind::interrupt());
    match (term, int) {
        (Ok(mut t), Ok(mut i)) => tokio::select! {
            _ = t.recv() => "SIGTERM",
            _ = i.recv() => "SIGINT",
        },
        _ => {
            // Without signal handlers (should not happen), only Ctrl-C through tokio.
            let _ = tokio::signal::ctrl_c().await;
            "SIGINT"
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test(flavor = "current_thread")]
    async fn every_listener_hears_it() {
        let t = ShutdownTrigger::new();
        let mut a = t.subscribe();
        let mut b = t.subscribe();
        t.trigger();
        a.recv().await;
        b.recv().await;
        assert!(a.is_shutdown() && b.is_shutdown());
        a.recv().await; // again: immediate
    }
}
