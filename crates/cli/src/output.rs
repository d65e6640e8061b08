//! Writing to the terminal without panicking: `say!` for stdout, `tell!` for stderr.
//!
//! `println!` panics when stdout is closed or full (`sosh run … > /dev/full`), after the
//! results are already in place. These macros remember a failed write instead; the command
//! then ends with exit code 1 and a message (see `exit_code`), and its results stay.

use std::io::Write as _;
use std::sync::atomic::{AtomicBool, Ordering};

static STDOUT_FAILED: AtomicBool = AtomicBool::new(false);

/// Writes `args` and a newline to stdout, remembering a failure.
pub fn say_line(args: std::fmt::Arguments<'_>) {
    let mut out = std::io::stdout().lock();
    if writeln!(out, "{args}").is_err() {
        STDOUT_FAILED.store(true, Ordering::SeqCst);
    }
}

/// Writes `args` to stdout (no newline), remembering a failure.
pub fn say_raw(args: std::fmt::Arguments<'_>) {
    let mut out = std::io::stdout().lock();
    if out.write_fmt(args).is_err() {
        STDOUT_FAILED.store(true, Ordering::SeqCst);
    }
}

/// Writes `args` and a newline to stderr; a failure there cannot be reported anywhere.
pub fn tell_line(args: std::fmt::Arguments<'_>) {
    let _ = writeln!(std::io::stderr().lock(), "{args}");
}

/// Flushes stdout; whether every write to it so far succeeded.
pub fn stdout_ok() -> bool {
    let flushed = std::io::stdout().lock().flush().is_ok();
    flushed && !STDOUT_FAILED.load(Ordering::SeqCst)
}

/// `println!` that never panics (see the module documentation).
#[macro_export]
macro_rules! say {
    () => { $crate::output::say_line(format_args!("")) };
    ($($t:tt)*) => { $crate::output::say_line(format_args!($($t)*)) };
}

/// `print!` that never panics (see the module documentation).
#[macro_export]
macro_rules! say_raw {
    ($($t:tt)*) => { $crate::output::say_raw(format_args!($($t)*)) };
}

/// `eprintln!` that never panics (see the module documentation).
#[macro_export]
macro_rules! tell {
    ($($t:tt)*) => { $crate::output::tell_line(format_args!($($t)*)) };
}
