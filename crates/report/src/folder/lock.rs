//! The lock of an output: `.<name>.lock` beside it, opened without following a symlink.

use std::fs;
use std::io::{Read as _, Write as _};
use std::path::{Path, PathBuf};

use anyhow::Context;

use super::{show, usage};

/// An exclusive lock on an output: `.<name>.lock` beside it, locked with the OS's advisory
/// file lock, which dies with its process (a killed run never blocks the next). The file is
/// opened without following a symbolic link and must be a regular file.
pub(super) struct OutputLock {
    pub(super) path: PathBuf,
    file: fs::File,
}

#[cfg(unix)]
fn open_lock_file(path: &Path) -> std::io::Result<fs::File> {
    use rustix::fs::{Mode, OFlags};
    let fd = rustix::fs::open(
        path,
        OFlags::RDWR | OFlags::CREATE | OFlags::NOFOLLOW | OFlags::CLOEXEC | OFlags::NONBLOCK,
        Mode::from_raw_mode(0o644),
    )?;
    let file = fs::File::from(fd);
    if !file.metadata()?.is_file() {
        return Err(std::io::Error::other("not a regular file"));
    }
    Ok(file)
}

#[cfg(not(unix))]
fn open_lock_file(path: &Path) -> std::io::Result<fs::File> {
    if fs::symlink_metadata(path).is_ok_and(|m| !m.is_file()) {
        return Err(std::io::Error::other("not a regular file"));
    }
    fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
}

impl OutputLock {
    pub(super) fn acquire(path: PathBuf, dest: &Path) -> anyhow::Result<Self> {
        loop {
            let mut file = open_lock_file(&path).map_err(|e| {
                usage(format!(
                    "--out {}: cannot use the lock file {} ({e}); remove it if no run is writing there",
                    show(dest),
                    show(&path)
                ))
            })?;
            match file.try_lock() {
                Ok(()) => {}
                Err(fs::TryLockError::WouldBlock) => {
                    let mut holder = String::new();
                    std::io::Read::read_to_string(&mut (&file).take(32), &mut holder).ok();
                    let holder = holder.trim();
                    anyhow::bail!(
                        "--out {}: another run (pid {}) is writing there (lock {}); wait for it or choose another folder",
                        show(dest),
                        if holder.is_empty() { "unknown" } else { holder },
                        show(&path)
                    );
                }
                Err(fs::TryLockError::Error(e)) => {
                    return Err(e).with_context(|| format!("locking {}", show(&path)));
                }
            }
            // Its previous holder removes the file when done; a lock on a removed file
            // guards nothing, so start again with the file now at that path.
            if same_file(&file, &path) {
                file.set_len(0)
                    .and_then(|()| write!(file, "{}", std::process::id()))
                    .with_context(|| format!("writing {}", show(&path)))?;
                return Ok(Self { path, file });
            }
        }
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        // Removed while still locked (the file is closed after this), see `acquire`; only if
        // the path still names this file.
        if same_file(&self.file, &self.path) {
            fs::remove_file(&self.path).ok();
        }
    }
}

#[cfg(unix)]
fn same_file(file: &fs::File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), fs::symlink_metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(_file: &fs::File, path: &Path) -> bool {
    path.exists()
}
