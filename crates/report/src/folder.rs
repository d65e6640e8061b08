//! Output folders that replace only what sosh wrote: staging, the lock, the manifest, and the
//! registry of writes in flight that a termination signal cleans up.
//!
//! The contract (README, "Output folders"):
//! - Every output folder holds `sosh-manifest.json`: the name, size and BLAKE3 checksum of
//!   each file sosh wrote there. A file is sosh's only if the manifest lists it with its
//!   present checksum; anything else in the folder (other files, changed files, sub-folders)
//!   is the user's.
//! - A folder holding user files is refused, listing them, before anything is computed. With
//!   `--force` the new files are written beside them; user files are never deleted or
//!   overwritten, a clash of names is refused.
//! - A run writes into `.<name>.staging-<pid>` beside the destination while holding the lock
//!   `.<name>.lock` (opened without following symlinks), and switches the staging folder in
//!   with one atomic exchange when the folder holds only sosh's files; beside user files
//!   (`--force`) each file is renamed in on its own, atomically, and the manifest last.
//! - A run's inputs (config, base, thresholds, shard folders) may not lie inside its output
//!   folder, and an `--out` that is a symbolic link is refused: both before computing.

mod lock;
mod manifest;

use std::fs;
use std::io::{Read as _, Write as _};
use std::path::{Component, Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use anyhow::Context;

use lock::OutputLock;
use manifest::{Contents, Manifest, ManifestFile};

/// A bad command-line value or output target (exit code 2, like a config error).
#[derive(Debug)]
pub struct UsageError(pub String);

impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

fn usage(message: String) -> anyhow::Error {
    anyhow::Error::new(UsageError(message))
}

/// File name of the manifest in every output folder.
pub const MANIFEST_FILE: &str = "sosh-manifest.json";

/// Longest folder or file name accepted for an output (its staging name adds about 30 bytes
/// to it, and most file systems allow 255).
const MAX_NAME_BYTES: usize = 200;

/// A name as it appears in a message: control characters escaped, at most 80 characters.
fn shorten(name: &str) -> String {
    let escaped: String = name.chars().flat_map(char::escape_debug).collect();
    if escaped.chars().count() <= 80 {
        escaped
    } else {
        let head: String = escaped.chars().take(60).collect();
        format!("{head}…({} chars)", name.chars().count())
    }
}

/// A path as it appears in a message (see [`shorten`]).
fn show(path: &Path) -> String {
    shorten(&path.display().to_string())
}

/// Checks an output path before anything is computed: a plain name as its last component,
/// not a symbolic link, a folder if it exists. Returns `(name, parent)`.
fn check_target(dest: &Path, want_dir: bool) -> anyhow::Result<(String, PathBuf)> {
    // `o/.` names `o` to the OS but not to `components()`, which drops the `.`: refuse it.
    let text = dest.as_os_str().to_string_lossy();
    let name = match dest.components().next_back() {
        Some(Component::Normal(n)) if !text.ends_with("/.") => n.to_string_lossy().into_owned(),
        _ => {
            return Err(usage(format!(
                "--out {}: needs a {} name as its last component (no `.` or `..`)",
                show(dest),
                if want_dir { "folder" } else { "file" }
            )));
        }
    };
    if name.len() > MAX_NAME_BYTES {
        return Err(usage(format!(
            "--out {}: name of {} bytes, at most {MAX_NAME_BYTES} allowed",
            show(dest),
            name.len()
        )));
    }
    match fs::symlink_metadata(dest) {
        Ok(m) if m.file_type().is_symlink() => {
            let to = fs::read_link(dest).map(|t| show(&t)).unwrap_or_default();
            return Err(usage(format!(
                "--out {}: is a symbolic link (to {to}); give the path it points to",
                show(dest)
            )));
        }
        Ok(m) if want_dir && !m.is_dir() => {
            return Err(usage(format!(
                "--out {}: exists and is not a folder",
                show(dest)
            )));
        }
        Ok(m) if !want_dir && !m.is_file() => {
            return Err(usage(format!(
                "--out {}: exists and is not a file",
                show(dest)
            )));
        }
        _ => {}
    }
    let parent = match dest.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    Ok((name, parent))
}

/// Refuses inputs that lie inside (or are) the output `dest`.
fn check_inputs(dest: &Path, parent: &Path, name: &str, inputs: &[&Path]) -> anyhow::Result<()> {
    let Ok(parent) = parent.canonicalize() else {
        return Ok(()); // a parent that does not exist yet holds no input
    };
    let dest_c = parent.join(name);
    for input in inputs {
        let Ok(input_c) = input.canonicalize() else {
            continue; // reading it fails with its own message
        };
        if input_c.starts_with(&dest_c) {
            return Err(usage(format!(
                "--out {}: holds {}, an input of this run; choose an output that holds none of its inputs",
                show(dest),
                show(input)
            )));
        }
    }
    Ok(())
}

/// What a write in flight has done so far, for the message of an interrupt.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Writing into the staging folder (or temporary file): nothing of the output changed.
    Staging,
    /// Renaming files in one by one beside user files.
    Moving,
    /// The new output is in place; the old one is being removed.
    Committed,
}

/// A staging folder (or file) and lock of a write in flight.
struct InFlight {
    id: u64,
    /// What a signal removes: the staging folder or temporary file, or after an exchange
    /// the folder holding the old outputs.
    path: PathBuf,
    lock: PathBuf,
    dest: PathBuf,
    phase: Phase,
}

static IN_FLIGHT: Mutex<Vec<InFlight>> = Mutex::new(Vec::new());
/// Outputs committed by this process, for the interrupt message.
static COMMITTED: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());
static NEXT_ID: AtomicU64 = AtomicU64::new(0);
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

fn in_flight() -> std::sync::MutexGuard<'static, Vec<InFlight>> {
    IN_FLIGHT.lock().unwrap_or_else(|e| e.into_inner())
}

fn committed() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    COMMITTED.lock().unwrap_or_else(|e| e.into_inner())
}

fn set_phase(id: u64, phase: Phase, path: Option<&Path>) {
    for f in in_flight().iter_mut().filter(|f| f.id == id) {
        f.phase = phase;
        if let Some(p) = path {
            f.path = p.to_path_buf();
        }
    }
}

/// Removes a staging folder of this process (all of it is sosh's), or a temporary file.
fn remove_staging(path: &Path) {
    let Ok(meta) = fs::symlink_metadata(path) else {
        return;
    };
    if !meta.is_dir() {
        fs::remove_file(path).ok();
        return;
    }
    // Other threads may still be writing: move the folder away first (their next file
    // cannot be created), then remove it until it is gone. The new name keeps the staging
    // prefix so a later run removes it should this fail.
    let dead = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .and_then(|n| {
            let (prefix, pid) = n.rsplit_once('-')?;
            Some(path.with_file_name(format!("{prefix}-dead-{pid}")))
        });
    let target = match dead {
        Some(d) if fs::rename(path, &d).is_ok() => d,
        _ => path.to_path_buf(),
    };
    for _ in 0..100 {
        if fs::remove_dir_all(&target).is_ok() || !target.exists() {
            break;
        }
    }
}

/// Called on a termination signal: removes every staging folder and lock file of this
/// process, says what is in place, and exits with `code` while holding the registry, so no
/// commit can start or be left half done.
pub fn abort_in_flight_and_exit(code: i32) -> ! {
    INTERRUPTED.store(true, Ordering::SeqCst);
    let guard = in_flight();
    let mut notes = Vec::new();
    for f in guard.iter() {
        match f.phase {
            Phase::Staging => remove_staging(&f.path),
            Phase::Moving => {
                remove_staging(&f.path);
                notes.push(format!(
                    "{} holds part of the new files, each complete",
                    show(&f.dest)
                ));
            }
            Phase::Committed => {
                // The committing thread may be removing the same files: repeat until the
                // folder is gone (a file it removes meanwhile reads as changed once).
                for _ in 0..100 {
                    if let Ok(old) = Contents::of(&f.path) {
                        old.remove_ours(&f.path);
                    }
                    if fs::symlink_metadata(&f.path).is_err() {
                        break;
                    }
                }
                notes.push(format!("the new results are in place in {}", show(&f.dest)));
            }
        }
        fs::remove_file(&f.lock).ok();
    }
    for dest in committed().iter() {
        notes.push(format!("the new results are in place in {}", show(dest)));
    }
    // Nothing may panic here: a closed stderr just loses the message.
    let message = if notes.is_empty() {
        "interrupted: no output written; earlier results stay".to_string()
    } else {
        format!("interrupted: {}", notes.join("; "))
    };
    let _ = writeln!(std::io::stderr(), "{message}");
    std::process::exit(code)
}

/// Whether a termination signal arrived.
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// Exchanges `staging` and `dest` in one step where the OS allows it; returns the path that
/// now holds the old contents.
fn exchange(staging: &Path, dest: &Path, old: &Path) -> anyhow::Result<PathBuf> {
    #[cfg(target_os = "linux")]
    {
        use rustix::fs::{CWD, RenameFlags, renameat_with};
        use rustix::io::Errno;
        match renameat_with(CWD, staging, CWD, dest, RenameFlags::EXCHANGE) {
            Ok(()) => return Ok(staging.to_path_buf()),
            // Filesystems without exchange fall back to two renames below.
            Err(Errno::INVAL | Errno::NOSYS | Errno::NOTSUP) => {}
            Err(e) => {
                return Err(std::io::Error::from(e))
                    .with_context(|| format!("moving results to {}", show(dest)));
            }
        }
    }
    // Not atomic: between the renames only `old` holds the results; the next run into
    // `dest` moves it back (see `Staging::create`).
    fs::rename(dest, old).with_context(|| format!("moving {} aside", show(dest)))?;
    if let Err(e) = fs::rename(staging, dest) {
        fs::rename(old, dest).ok();
        return Err(e).with_context(|| format!("moving results to {}", show(dest)));
    }
    Ok(old.to_path_buf())
}

/// A folder beside the destination where outputs are written first; [`Staging::commit`]
/// puts them in place of sosh's old files there, and dropping it uncommitted removes
/// everything written. See the module documentation for the contract.
pub struct Staging {
    dir: PathBuf,
    dest: PathBuf,
    old: PathBuf,
    force: bool,
    id: u64,
    committed: bool,
    _lock: OutputLock,
}

impl Staging {
    /// [`Staging::create_for`] a run without input files.
    pub fn create(dest: &Path, force: bool) -> anyhow::Result<Self> {
        Self::create_for(dest, force, &[])
    }

    /// Checks `dest` and the run's `inputs`, locks `dest`, removes staging folders left by
    /// killed runs, and creates the staging folder. An existing `dest` holding anything sosh
    /// did not write is refused (the message lists it) unless `force`; an input inside
    /// `dest` or a symbolic link as `dest` are always refused. Errors are
    /// [`UsageError`]s, except an unwritable parent and a lock held by another run.
    pub fn create_for(dest: &Path, force: bool, inputs: &[&Path]) -> anyhow::Result<Self> {
        let (name, parent) = check_target(dest, true)?;
        check_inputs(dest, &parent, &name, inputs)?;
        fs::create_dir_all(&parent)
            .with_context(|| format!("--out {}: creating {}", show(dest), show(&parent)))?;
        let lock = OutputLock::acquire(parent.join(format!(".{name}.lock")), dest)?;
        // Holding the lock, every other staging folder of `dest` belongs to a dead run.
        let staging_prefix = format!(".{name}.staging-");
        let old_prefix = format!(".{name}.old-");
        if let Ok(entries) = fs::read_dir(&parent) {
            for e in entries.filter_map(|e| e.ok()) {
                let n = e.file_name().to_string_lossy().into_owned();
                if !e.file_type().is_ok_and(|t| t.is_dir()) {
                    continue;
                }
                if n.starts_with(&staging_prefix) {
                    fs::remove_dir_all(e.path()).ok();
                } else if n.starts_with(&old_prefix) {
                    if dest.exists() {
                        if let Ok(old) = Contents::of(&e.path()) {
                            old.remove_ours(&e.path());
                        }
                    } else {
                        // A run killed between the two renames of the fallback switch.
                        fs::rename(e.path(), dest).ok();
                    }
                }
            }
        }
        if dest.is_dir() && !force {
            let contents = Contents::of(dest)?;
            if !contents.foreign.is_empty() {
                return Err(usage(format!(
                    "--out {}: holds files sosh did not write: {}; choose another folder, or pass --force to write beside them (they are kept)",
                    show(dest),
                    contents.foreign_list()
                )));
            }
        }
        let pid = std::process::id();
        let dir = parent.join(format!("{staging_prefix}{pid}"));
        let id = NEXT_ID.fetch_add(1, Ordering::SeqCst);
        let mut flight = in_flight();
        fs::create_dir(&dir)
            .with_context(|| format!("--out {}: cannot write in {}", show(dest), show(&parent)))?;
        flight.push(InFlight {
            id,
            path: dir.clone(),
            lock: lock.path.clone(),
            dest: dest.to_path_buf(),
            phase: Phase::Staging,
        });
        drop(flight);
        Ok(Self {
            dir,
            dest: dest.to_path_buf(),
            old: parent.join(format!("{old_prefix}{pid}")),
            force,
            id,
            committed: false,
            _lock: lock,
        })
    }

    /// The staging folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Path of `name` inside the staging folder.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// Puts the staged files in place of sosh's old files at the destination and writes its
    /// manifest; returns the destination's new files (the manifest included).
    pub fn commit(mut self) -> anyhow::Result<Vec<PathBuf>> {
        let new = Manifest::of_dir(&self.dir)?;
        new.write(&self.dir.join(MANIFEST_FILE))?;
        let mut names: Vec<String> = new.files.keys().cloned().collect();
        names.push(MANIFEST_FILE.into());
        names.sort();
        let written = names.iter().map(|n| self.dest.join(n)).collect();
        let flight = in_flight();
        if fs::symlink_metadata(&self.dest).is_err() {
            fs::rename(&self.dir, &self.dest)
                .with_context(|| format!("moving results to {}", show(&self.dest)))?;
            self.finish(flight, None);
            return Ok(written);
        }
        // Looked at again under the lock: the user may have added files during the run.
        let old = Contents::of(&self.dest)?;
        if old.foreign.is_empty() {
            let old_dir = exchange(&self.dir, &self.dest, &self.old)?;
            self.finish(flight, Some((old, old_dir)));
            return Ok(written);
        }
        if !self.force {
            return Err(usage(format!(
                "--out {}: files sosh did not write appeared during the run: {}; nothing was replaced",
                show(&self.dest),
                old.foreign_list()
            )));
        }
        let clash: Vec<&str> = old
            .foreign
            .iter()
            .map(|(n, _)| n.as_str())
            .filter(|n| new.files.contains_key(*n) || *n == MANIFEST_FILE)
            .collect();
        if !clash.is_empty() {
            return Err(usage(format!(
                "--out {}: would overwrite {}, which sosh did not write; move it away or choose another folder",
                show(&self.dest),
                clash
                    .iter()
                    .map(|n| shorten(n))
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        // Beside user files: a manifest accepting old and new sums first, so an interrupt
        // leaves every file recognisable; then each file, then the final manifest.
        let mut both = new.clone();
        for (name, sums) in &old.manifest.files {
            if old.ours.contains(name) {
                both.files
                    .entry(name.clone())
                    .or_default()
                    .extend(sums.clone());
            }
        }
        let tmp = self.dir.join(format!(".{MANIFEST_FILE}.both"));
        both.write(&tmp)?;
        fs::rename(&tmp, self.dest.join(MANIFEST_FILE))
            .with_context(|| format!("writing {}", show(&self.dest.join(MANIFEST_FILE))))?;
        drop(flight);
        set_phase(self.id, Phase::Moving, None);
        for name in new.files.keys() {
            fs::rename(self.dir.join(name), self.dest.join(name))
                .with_context(|| format!("moving {name} to {}", show(&self.dest)))?;
        }
        for name in old.ours.iter().filter(|n| !new.files.contains_key(*n)) {
            fs::remove_file(self.dest.join(name)).ok();
        }
        let flight = in_flight();
        fs::rename(self.dir.join(MANIFEST_FILE), self.dest.join(MANIFEST_FILE))
            .with_context(|| format!("writing {}", show(&self.dest.join(MANIFEST_FILE))))?;
        fs::remove_dir(&self.dir).ok();
        self.finish(flight, None);
        Ok(written)
    }

    /// Records the commit and removes sosh's old files (`old`: what the old folder held and
    /// where it is now).
    fn finish(
        &mut self,
        mut flight: std::sync::MutexGuard<'static, Vec<InFlight>>,
        old: Option<(Contents, PathBuf)>,
    ) {
        self.committed = true;
        committed().push(self.dest.clone());
        match old {
            None => flight.retain(|f| f.id != self.id),
            Some((contents, dir)) => {
                // Until the old files are gone, a signal removes them instead.
                for f in flight.iter_mut().filter(|f| f.id == self.id) {
                    f.phase = Phase::Committed;
                    f.path = dir.clone();
                }
                drop(flight);
                contents.remove_ours(&dir);
                in_flight().retain(|f| f.id != self.id);
            }
        }
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.committed {
            let mut flight = in_flight();
            fs::remove_dir_all(&self.dir).ok();
            flight.retain(|f| f.id != self.id);
        }
    }
}

/// One output file written whole or not at all: into `.<name>.tmp-<pid>` beside it, under
/// the lock `.<name>.lock`, then renamed over the destination. An existing destination is
/// replaced only if it begins with `header` (a file of the same kind that sosh wrote).
pub struct StagedFile {
    tmp: PathBuf,
    dest: PathBuf,
    id: u64,
    committed: bool,
    _lock: OutputLock,
}

impl StagedFile {
    /// Checks `dest` (not a folder or symlink, not one of `inputs`, absent or starting with
    /// `header`) and locks it, before anything is computed.
    pub fn create(dest: &Path, header: &str, inputs: &[&Path]) -> anyhow::Result<Self> {
        let (name, parent) = check_target(dest, false)?;
        if let Ok(dest_c) = dest.canonicalize() {
            for input in inputs {
                if input.canonicalize().is_ok_and(|i| i == dest_c) {
                    return Err(usage(format!(
                        "--out {}: is an input of this run ({}); choose another file",
                        show(dest),
                        show(input)
                    )));
                }
            }
        }
        if dest.exists() {
            let mut start = vec![0u8; header.len()];
            let same_kind = fs::File::open(dest)
                .and_then(|mut f| f.read_exact(&mut start))
                .is_ok_and(|()| start == header.as_bytes());
            if !same_kind {
                return Err(usage(format!(
                    "--out {}: exists and is not a file of this kind that sosh wrote; choose another file or move it away",
                    show(dest)
                )));
            }
        }
        fs::create_dir_all(&parent)
            .with_context(|| format!("--out {}: creating {}", show(dest), show(&parent)))?;
        let lock = OutputLock::acquire(parent.join(format!(".{name}.lock")), dest)?;
        let tmp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
        let id = NEXT_ID.fetch_add(1, Ordering::SeqCst);
        in_flight().push(InFlight {
            id,
            path: tmp.clone(),
            lock: lock.path.clone(),
            dest: dest.to_path_buf(),
            phase: Phase::Staging,
        });
        Ok(Self {
            tmp,
            dest: dest.to_path_buf(),
            id,
            committed: false,
            _lock: lock,
        })
    }

    /// Writes `text` and renames it over the destination.
    pub fn commit(mut self, text: &str) -> anyhow::Result<()> {
        let mut file = fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&self.tmp)
            .with_context(|| format!("--out {}: creating {}", show(&self.dest), show(&self.tmp)))?;
        file.write_all(text.as_bytes())
            .and_then(|()| file.sync_all())
            .with_context(|| format!("writing {}", show(&self.tmp)))?;
        let mut flight = in_flight();
        fs::rename(&self.tmp, &self.dest)
            .with_context(|| format!("writing {}", show(&self.dest)))?;
        self.committed = true;
        committed().push(self.dest.clone());
        flight.retain(|f| f.id != self.id);
        Ok(())
    }
}

impl Drop for StagedFile {
    fn drop(&mut self) {
        if !self.committed {
            let mut flight = in_flight();
            fs::remove_file(&self.tmp).ok();
            flight.retain(|f| f.id != self.id);
        }
    }
}

#[cfg(test)]
mod tests;
