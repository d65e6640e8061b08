//! Writing to the terminal without panicking: `say!` for stdout, `tell!` for stderr, and the
//! output mode every command shares (`--quiet`, `--json`).
//!
//! With `--quiet` a command prints nothing but errors (`say!` and `tell!` are silent, progress
//! too). With `--json` it prints one JSON document on stdout, through [`say_json`], describing
//! what it computed and wrote; its human-readable lines (`say!`) are left out, while warnings
//! and progress still go to stderr unless `--quiet` is given as well. Errors always reach
//! stderr through [`tell_error`].
//!
//! `println!` panics when stdout is closed or full (`sosh run … > /dev/full`), after the
//! results are already in place. These macros remember a failed write instead; the command
//! then ends with exit code 1 and a message (see `exit_code`), and its results stay.

use std::io::Write as _;
use std::sync::atomic::{AtomicBool, Ordering};

static STDOUT_FAILED: AtomicBool = AtomicBool::new(false);
static QUIET: AtomicBool = AtomicBool::new(false);
static JSON: AtomicBool = AtomicBool::new(false);

/// The output flags every command takes.
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct OutputArgs {
    /// Print nothing but errors (no progress, no warnings, no summary).
    #[arg(long, global = true)]
    pub quiet: bool,
    /// Print one JSON document on stdout describing what was computed and written, instead
    /// of the text summary.
    #[arg(long, global = true)]
    pub json: bool,
}

impl OutputArgs {
    /// Sets the output mode of this process.
    pub fn install(self) {
        QUIET.store(self.quiet, Ordering::SeqCst);
        JSON.store(self.json, Ordering::SeqCst);
    }
}

/// Whether `--quiet` was given: nothing but errors is printed.
pub fn quiet() -> bool {
    QUIET.load(Ordering::SeqCst)
}

/// Whether `--json` was given: stdout holds one JSON document.
pub fn json() -> bool {
    JSON.load(Ordering::SeqCst)
}

/// Writes the command's JSON document (pretty, one trailing newline) to stdout.
pub fn say_json(value: &serde_json::Value) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    say_line_always(format_args!("{text}"));
    Ok(())
}

/// Writes `args` and a newline to stdout whatever the mode, remembering a failure.
fn say_line_always(args: std::fmt::Arguments<'_>) {
    let mut out = std::io::stdout().lock();
    if writeln!(out, "{args}").is_err() {
        STDOUT_FAILED.store(true, Ordering::SeqCst);
    }
}

/// Writes `args` and a newline to stdout, remembering a failure; nothing with `--quiet` or
/// `--json`.
pub fn say_line(args: std::fmt::Arguments<'_>) {
    if quiet() || json() {
        return;
    }
    say_line_always(args);
}

/// Writes `args` to stdout (no newline), remembering a failure; nothing with `--quiet` or
/// `--json`.
pub fn say_raw(args: std::fmt::Arguments<'_>) {
    if quiet() || json() {
        return;
    }
    let mut out = std::io::stdout().lock();
    if out.write_fmt(args).is_err() {
        STDOUT_FAILED.store(true, Ordering::SeqCst);
    }
}

/// Writes `args` and a newline to stderr (nothing with `--quiet`); a failure there cannot be
/// reported anywhere.
pub fn tell_line(args: std::fmt::Arguments<'_>) {
    if quiet() {
        return;
    }
    tell_error(args);
}

/// Writes an error line to stderr, whatever the mode.
pub fn tell_error(args: std::fmt::Arguments<'_>) {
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

/// `eprintln!` that never panics and is silent with `--quiet` (see the module documentation).
#[macro_export]
macro_rules! tell {
    ($($t:tt)*) => { $crate::output::tell_line(format_args!($($t)*)) };
}
