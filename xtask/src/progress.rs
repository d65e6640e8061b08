//! Progress on stderr for long commands: a counter redrawn at most four times a second.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Counts finished units of work from any thread and reports `label: done/total`.
pub struct Progress {
    label: String,
    total: usize,
    done: AtomicUsize,
    start: Instant,
    last: Mutex<Instant>,
}

impl Progress {
    /// A counter for `total` units.
    pub fn new(label: impl Into<String>, total: usize) -> Self {
        let now = Instant::now();
        Self {
            label: label.into(),
            total,
            done: AtomicUsize::new(0),
            start: now,
            last: Mutex::new(now),
        }
    }

    /// Marks one unit done.
    pub fn tick(&self) {
        let d = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        // try_lock: a busy reporter is skipped, never waited for.
        if let Ok(mut last) = self.last.try_lock()
            && last.elapsed() > Duration::from_millis(250)
        {
            *last = Instant::now();
            eprint!("\r{}: {d}/{}", self.label, self.total);
        }
    }

    /// Prints the final count and the elapsed time.
    pub fn finish(&self) {
        eprintln!(
            "\r{}: {}/{} in {:.1} s",
            self.label,
            self.done.load(Ordering::Relaxed),
            self.total,
            self.start.elapsed().as_secs_f64()
        );
    }
}
