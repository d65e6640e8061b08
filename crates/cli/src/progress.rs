//! Progress on stderr for long commands: an indicatif bar with rate and ETA on a terminal,
//! plain periodic lines (no carriage returns) when stderr is a file or a pipe, nothing when
//! quiet.

use std::io::IsTerminal;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

/// Seconds between plain lines when stderr is not a terminal.
const PLAIN_EVERY: Duration = Duration::from_secs(10);

enum Sink {
    Bar(ProgressBar),
    Plain { last: Mutex<Instant> },
    Quiet,
}

/// Counts finished units of work from any thread and reports `label: done/total`.
pub struct Progress {
    label: String,
    total: usize,
    done: AtomicUsize,
    start: Instant,
    sink: Sink,
}

impl Progress {
    /// A counter for `total` units.
    pub fn new(label: impl Into<String>, total: usize) -> Self {
        Self::new_quiet(label, total, false)
    }

    /// A counter that reports nothing when `quiet`.
    pub fn new_quiet(label: impl Into<String>, total: usize, quiet: bool) -> Self {
        let label = label.into();
        let sink = if quiet || crate::output::quiet() {
            Sink::Quiet
        } else if std::io::stderr().is_terminal() {
            let bar = ProgressBar::new(total as u64);
            if let Ok(style) = ProgressStyle::with_template(
                "{prefix} [{bar:30}] {pos}/{len} {per_sec} ETA {eta} ({elapsed})",
            ) {
                bar.set_style(style.progress_chars("=> "));
            }
            bar.set_prefix(label.clone());
            Sink::Bar(bar)
        } else {
            Sink::Plain {
                last: Mutex::new(Instant::now()),
            }
        };
        Self {
            label,
            total,
            done: AtomicUsize::new(0),
            start: Instant::now(),
            sink,
        }
    }

    /// Marks one unit done.
    pub fn tick(&self) {
        let d = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        match &self.sink {
            Sink::Bar(bar) => bar.inc(1),
            // try_lock: a busy reporter is skipped, never waited for.
            Sink::Plain { last } => {
                if let Ok(mut last) = last.try_lock()
                    && last.elapsed() >= PLAIN_EVERY
                {
                    *last = Instant::now();
                    crate::tell!("{}", self.line(d));
                }
            }
            Sink::Quiet => {}
        }
    }

    fn line(&self, d: usize) -> String {
        let secs = self.start.elapsed().as_secs_f64();
        let rate = d as f64 / secs.max(1e-9);
        let eta = (self.total.saturating_sub(d)) as f64 / rate.max(1e-9);
        format!(
            "{}: {d}/{} ({rate:.1}/s, ETA {eta:.0} s)",
            self.label, self.total
        )
    }

    /// Prints the final count and the elapsed time.
    pub fn finish(&self) {
        let done = self.done.load(Ordering::Relaxed);
        let secs = self.start.elapsed().as_secs_f64();
        match &self.sink {
            Sink::Bar(bar) => {
                bar.finish_and_clear();
                crate::tell!("{}: {done}/{} in {secs:.1} s", self.label, self.total);
            }
            Sink::Plain { .. } => {
                crate::tell!("{}: {done}/{} in {secs:.1} s", self.label, self.total);
            }
            Sink::Quiet => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_from_many_threads() {
        let p = Progress::new_quiet("t", 1000, true);
        std::thread::scope(|s| {
            for _ in 0..4 {
                s.spawn(|| (0..250).for_each(|_| p.tick()));
            }
        });
        assert_eq!(p.done.load(Ordering::Relaxed), 1000);
        let line = p.line(500);
        assert!(
            line.starts_with("t: 500/1000 (") && !line.contains('\r'),
            "{line}"
        );
        p.finish();
    }
}
