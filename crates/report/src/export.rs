//! Output files: parquet tables with provenance metadata, and output folders that are
//! replaced whole or not at all.
//!
//! A run writes into `.<name>.staging-<pid>` beside its destination `<name>`, holding the
//! lock file `.<name>.lock`, and switches the staging folder in with one atomic rename
//! (an exchange on Linux), so a kill at any moment leaves either the old complete folder or
//! the new one. The signal handler installed by `main` removes in-flight staging folders.

use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use anyhow::Context;
use polars::prelude::{
    Column, DataFrame, DataType, Float64Chunked, IntoColumn, KeyValueMetadata, ParquetReader,
    ParquetWriter, PolarsResult, SerReader,
};
/// Writes `columns` as one parquet file. NaN and ±inf in a float column are written as null,
/// so no reader ever sees a non-finite result (an undefined value is missing, not a number).
pub fn write_parquet(path: &Path, columns: Vec<Column>) -> anyhow::Result<()> {
    write_parquet_with(path, columns, &[])
}

/// A float column with its NaN and ±inf replaced by null (other columns unchanged).
fn non_finite_to_null(column: Column) -> PolarsResult<Column> {
    if column.dtype() != &DataType::Float64 {
        return Ok(column);
    }
    let ca = column.f64()?;
    if !ca.iter().any(|v| v.is_some_and(|x| !x.is_finite())) {
        return Ok(column);
    }
    let cleaned: Float64Chunked = ca.iter().map(|v| v.filter(|x| x.is_finite())).collect();
    Ok(cleaned.with_name(column.name().clone()).into_column())
}

/// Reads a parquet file into a data frame.
pub fn read_parquet(path: &Path) -> anyhow::Result<DataFrame> {
    let file = fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    ParquetReader::new(file)
        .finish()
        .with_context(|| format!("reading {}", path.display()))
}

/// Reads a parquet file back and returns its column names and row count.
pub fn parquet_columns(path: &Path) -> anyhow::Result<(Vec<String>, usize)> {
    let df = read_parquet(path)?;
    let names = df
        .get_column_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    Ok((names, df.height()))
}

/// Writes `columns` as one parquet file carrying `metadata` as file-level key-value pairs.
pub fn write_parquet_with(
    path: &Path,
    columns: Vec<Column>,
    metadata: &[(String, String)],
) -> anyhow::Result<()> {
    let columns = columns
        .into_iter()
        .map(non_finite_to_null)
        .collect::<PolarsResult<Vec<_>>>()
        .with_context(|| format!("preparing {}", path.display()))?;
    let df = DataFrame::new_infer_height(columns)
        .with_context(|| format!("building table for {}", path.display()))?;
    write_frame(path, df, metadata)
}

fn write_frame(
    path: &Path,
    mut df: DataFrame,
    metadata: &[(String, String)],
) -> anyhow::Result<()> {
    let file = fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let kv = (!metadata.is_empty()).then(|| KeyValueMetadata::from_static(metadata.to_vec()));
    ParquetWriter::new(file)
        .with_key_value_metadata(kv)
        .finish(&mut df)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// Rewrites every parquet file directly in `dir` with `metadata` attached (the tables of
/// every module get the same provenance without each writer knowing about it).
pub fn stamp_parquet_files(dir: &Path, metadata: &[(String, String)]) -> anyhow::Result<()> {
    let mut names: Vec<PathBuf> = fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "parquet"))
        .collect();
    names.sort();
    for path in names {
        let file = fs::File::open(&path).with_context(|| format!("opening {}", path.display()))?;
        let df = ParquetReader::new(file)
            .finish()
            .with_context(|| format!("reading {}", path.display()))?;
        let tmp = path.with_extension("parquet.tmp");
        write_frame(&tmp, df, metadata)?;
        fs::rename(&tmp, &path).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// The file-level key-value metadata of a parquet file.
pub fn parquet_metadata(path: &Path) -> anyhow::Result<Vec<(String, String)>> {
    let file = fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let mut reader = ParquetReader::new(file);
    let meta = reader
        .get_metadata()
        .with_context(|| format!("reading {}", path.display()))?;
    Ok(meta
        .key_value_metadata
        .iter()
        .flatten()
        .map(|kv| (kv.key.clone(), kv.value.clone().unwrap_or_default()))
        .collect())
}

/// The checkout this binary was built from, at run time: `(commit, dirty)` (dirty: changes
/// to tracked files outside `results/` and `docs/`), or `None`
/// outside a git checkout or without git.
pub fn git_commit() -> Option<(String, bool)> {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .arg("-C")
            .arg(root)
            .args(args)
            .stderr(std::process::Stdio::null())
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let commit = git(&["rev-parse", "HEAD"])?;
    // Outputs (results/, and docs/ blocks refreshed from them) being regenerated do not make
    // the code that produces them dirty.
    let dirty = git(&[
        "status",
        "--porcelain",
        "--untracked-files=no",
        "--",
        ".",
        ":(exclude)results",
        ":(exclude)docs",
    ])
    .is_some_and(|s| !s.is_empty());
    Some((commit, dirty))
}

/// A label as a file-name stem: letters, digits, `_` and `-` kept, anything else `_`.
pub fn sanitize(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Whether `dir` holds files committed to git (or, without git, any file at all).
pub fn holds_committed_files(dir: &Path) -> bool {
    if !dir.is_dir() {
        return false;
    }
    let listed = std::process::Command::new("git")
        .arg("ls-files")
        .arg("--")
        .arg(dir)
        .stderr(std::process::Stdio::null())
        .output()
        .ok()
        .filter(|o| o.status.success());
    match listed {
        Some(o) => !o.stdout.is_empty(),
        None => fs::read_dir(dir).is_ok_and(|mut e| e.next().is_some()),
    }
}

/// Provenance of one output folder: the config files that made it, and `run.json`.
///
/// `run.json` holds everything (tool version, git commit, command line, seed, timings);
/// parquet files carry only the values that do not change between identical runs (version,
/// seed, trials and the config texts), so results stay byte-comparable across runs, output
/// folders and merges of sweep shards.
pub struct Provenance {
    /// Config files written into the folder, `(file name, text)`: `config.toml` for a run,
    /// `sweep.toml` and `base.toml` for a sweep. In parquet metadata each is `sosh.<stem>`.
    pub configs: Vec<(String, String)>,
    /// The input given on the command line (config, sweep file or shard folder).
    pub config_path: PathBuf,
    /// Master seed, if one seed applies to everything in the folder.
    pub seed: Option<u64>,
    /// Monte Carlo trials, if one count applies to everything in the folder.
    pub trials: Option<usize>,
    /// Further `run.json` entries (never in parquet metadata).
    pub extra: Vec<(&'static str, serde_json::Value)>,
    /// Wall-clock seconds per phase, in order.
    pub timings: Vec<(&'static str, f64)>,
}

impl Provenance {
    /// Provenance of a run of one resolved experiment config (`config.toml`).
    pub fn run(config_toml: String, config_path: &Path, seed: u64, trials: usize) -> Self {
        Self {
            configs: vec![("config.toml".into(), config_toml)],
            config_path: config_path.to_path_buf(),
            seed: Some(seed),
            trials: Some(trials),
            extra: Vec::new(),
            timings: Vec::new(),
        }
    }

    /// Key-value metadata for parquet files: tool version, seed, trials and the configs.
    pub fn parquet_metadata(&self) -> Vec<(String, String)> {
        let mut meta = vec![("sosh.version".into(), env!("CARGO_PKG_VERSION").into())];
        if let Some(seed) = self.seed {
            meta.push(("sosh.seed".into(), seed.to_string()));
        }
        if let Some(trials) = self.trials {
            meta.push(("sosh.trials".into(), trials.to_string()));
        }
        for (name, text) in &self.configs {
            let stem = name.strip_suffix(".toml").unwrap_or(name);
            meta.push((format!("sosh.{stem}"), text.clone()));
        }
        meta
    }

    /// Writes the config files and `run.json` into `dir` and stamps its parquet files.
    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        for (name, text) in &self.configs {
            fs::write(dir.join(name), text).with_context(|| format!("writing {name}"))?;
        }
        let (commit, dirty) = match git_commit() {
            Some((c, d)) => (serde_json::Value::from(c), serde_json::Value::from(d)),
            None => (serde_json::Value::Null, serde_json::Value::Null),
        };
        let started = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        let timings: serde_json::Map<String, serde_json::Value> = self
            .timings
            .iter()
            .map(|(k, v)| ((*k).to_string(), serde_json::Value::from(*v)))
            .collect();
        let mut run = serde_json::json!({
            "tool": "sosh xtask",
            "version": env!("CARGO_PKG_VERSION"),
            "git_commit": commit,
            "git_dirty": dirty,
            "command": std::env::args().collect::<Vec<_>>(),
            "config_path": self.config_path.display().to_string(),
            "configs": self.configs.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>(),
            "seed": self.seed,
            "trials": self.trials,
            "threads": rayon::current_num_threads(),
            "finished_unix_s": started,
            "timings_s": timings,
        });
        if let Some(obj) = run.as_object_mut() {
            for (k, v) in &self.extra {
                obj.insert((*k).to_string(), v.clone());
            }
        }
        let text = serde_json::to_string_pretty(&run).context("serializing run.json")?;
        fs::write(dir.join("run.json"), text + "\n").context("writing run.json")?;
        stamp_parquet_files(dir, &self.parquet_metadata())
    }
}

/// A bad command-line value (exit code 2, like a config error).
#[derive(Debug)]
pub struct UsageError(pub String);

impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

/// Staging folders and lock files of runs in flight, removed by `abort_in_flight_and_exit`.
struct InFlight {
    id: u64,
    staging: PathBuf,
    lock: PathBuf,
}

static IN_FLIGHT: Mutex<Vec<InFlight>> = Mutex::new(Vec::new());
static NEXT_ID: AtomicU64 = AtomicU64::new(0);
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

fn in_flight() -> std::sync::MutexGuard<'static, Vec<InFlight>> {
    IN_FLIGHT.lock().unwrap_or_else(|e| e.into_inner())
}

/// Called on a termination signal: removes every staging folder and lock file of this
/// process and exits with `code` while holding the registry, so no commit can start or be
/// left half done.
pub fn abort_in_flight_and_exit(code: i32) -> ! {
    INTERRUPTED.store(true, Ordering::SeqCst);
    let guard = in_flight();
    for f in guard.iter() {
        // Other threads may still be writing: move the folder away first (their next file
        // cannot be created), then remove it until it is gone. The new name keeps the
        // staging prefix so a later run removes it should this fail.
        let name = f
            .staging
            .file_name()
            .map(|n| n.to_string_lossy().into_owned());
        let dead = name.and_then(|n| {
            let (prefix, pid) = n.rsplit_once('-')?;
            Some(f.staging.with_file_name(format!("{prefix}-dead-{pid}")))
        });
        let target = match dead {
            Some(d) if fs::rename(&f.staging, &d).is_ok() => d,
            _ => f.staging.clone(),
        };
        for _ in 0..100 {
            if fs::remove_dir_all(&target).is_ok() || !target.exists() {
                break;
            }
        }
        fs::remove_file(&f.lock).ok();
    }
    eprintln!("interrupted: no output written");
    std::process::exit(code)
}

/// Whether a termination signal arrived.
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// An exclusive lock on an output folder: `.<name>.lock` beside it, locked with the OS's
/// advisory file lock, which dies with its process (a killed run never blocks the next).
struct OutputLock {
    path: PathBuf,
    _file: fs::File,
}

impl OutputLock {
    fn acquire(path: PathBuf, dest: &Path) -> anyhow::Result<Self> {
        loop {
            let mut file = fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .with_context(|| {
                    format!("--out {}: cannot create {}", dest.display(), path.display())
                })?;
            match file.try_lock() {
                Ok(()) => {}
                Err(fs::TryLockError::WouldBlock) => {
                    let holder = fs::read_to_string(&path).unwrap_or_default();
                    let holder = holder.trim();
                    anyhow::bail!(
                        "--out {}: another run (pid {}) is writing there (lock {}); wait for it or choose another folder",
                        dest.display(),
                        if holder.is_empty() { "unknown" } else { holder },
                        path.display()
                    );
                }
                Err(fs::TryLockError::Error(e)) => {
                    return Err(e).with_context(|| format!("locking {}", path.display()));
                }
            }
            // Its previous holder removes the file when done; a lock on a removed file
            // guards nothing, so start again with the file now at that path.
            if same_file(&file, &path) {
                file.set_len(0)
                    .and_then(|()| write!(file, "{}", std::process::id()))
                    .with_context(|| format!("writing {}", path.display()))?;
                return Ok(Self { path, _file: file });
            }
        }
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        // Removed while still locked (the file is closed after this), see `acquire`.
        fs::remove_file(&self.path).ok();
    }
}

#[cfg(unix)]
fn same_file(file: &fs::File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(_file: &fs::File, path: &Path) -> bool {
    path.exists()
}

/// Whether `dir` may be replaced: empty, or holding what a run writes.
fn looks_like_output(dir: &Path) -> bool {
    let Ok(entries) = fs::read_dir(dir) else {
        return false;
    };
    let names: Vec<String> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.is_empty()
        || names
            .iter()
            .any(|n| n == "run.json" || n == "table.md" || n.ends_with(".parquet"))
}

/// Replaces `dest` by `staging` in one step where the OS allows it; returns the path that now
/// holds the old contents, if there were any.
fn switch_in(staging: &Path, dest: &Path, old: &Path) -> anyhow::Result<Option<PathBuf>> {
    if !dest.exists() {
        fs::rename(staging, dest)
            .with_context(|| format!("moving results to {}", dest.display()))?;
        return Ok(None);
    }
    #[cfg(target_os = "linux")]
    {
        use rustix::fs::{CWD, RenameFlags, renameat_with};
        use rustix::io::Errno;
        match renameat_with(CWD, staging, CWD, dest, RenameFlags::EXCHANGE) {
            Ok(()) => return Ok(Some(staging.to_path_buf())),
            // Filesystems without exchange fall back to two renames below.
            Err(Errno::INVAL | Errno::NOSYS | Errno::NOTSUP) => {}
            Err(e) => {
                return Err(std::io::Error::from(e))
                    .with_context(|| format!("moving results to {}", dest.display()));
            }
        }
    }
    // Not atomic: between the renames only `old` holds the results; the next run into
    // `dest` moves it back (see `Staging::create`).
    fs::rename(dest, old).with_context(|| format!("moving {} aside", dest.display()))?;
    if let Err(e) = fs::rename(staging, dest) {
        fs::rename(old, dest).ok();
        return Err(e).with_context(|| format!("moving results to {}", dest.display()));
    }
    Ok(Some(old.to_path_buf()))
}

/// A folder beside the destination where outputs are written first; [`Staging::commit`]
/// switches it in for the destination (whose old files all go), and dropping it uncommitted
/// removes everything written.
pub struct Staging {
    dir: PathBuf,
    dest: PathBuf,
    old: PathBuf,
    id: u64,
    committed: bool,
    _lock: OutputLock,
}

impl Staging {
    /// Locks `dest` and creates its staging folder; refuses to replace a folder that does not
    /// look like results (see [`Staging::create`]).
    pub fn new(dest: &Path) -> anyhow::Result<Self> {
        Self::create(dest, false)
    }

    /// Locks `dest`, removes staging folders left by killed runs, and creates the staging
    /// folder. An existing `dest` must be empty or hold results (`run.json`, `table.md` or
    /// parquet files) unless `force`.
    pub fn create(dest: &Path, force: bool) -> anyhow::Result<Self> {
        let usage = |m: String| anyhow::Error::new(UsageError(m));
        let name = match dest.file_name() {
            Some(n)
                if dest
                    .components()
                    .next_back()
                    .is_some_and(|c| matches!(c, std::path::Component::Normal(_))) =>
            {
                n.to_string_lossy().into_owned()
            }
            _ => {
                return Err(usage(format!(
                    "--out {}: needs a folder name as its last component",
                    dest.display()
                )));
            }
        };
        let parent = match dest.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        if dest.exists() && !dest.is_dir() {
            return Err(usage(format!(
                "--out {}: exists and is not a folder",
                dest.display()
            )));
        }
        fs::create_dir_all(&parent)
            .with_context(|| format!("--out {}: creating {}", dest.display(), parent.display()))?;
        let lock = OutputLock::acquire(parent.join(format!(".{name}.lock")), dest)?;
        // Holding the lock, every other staging folder of `dest` belongs to a dead run.
        let staging_prefix = format!(".{name}.staging-");
        let old_prefix = format!(".{name}.old-");
        if let Ok(entries) = fs::read_dir(&parent) {
            for e in entries.filter_map(|e| e.ok()) {
                let n = e.file_name().to_string_lossy().into_owned();
                if n.starts_with(&staging_prefix) {
                    fs::remove_dir_all(e.path()).ok();
                } else if n.starts_with(&old_prefix) {
                    if dest.exists() {
                        fs::remove_dir_all(e.path()).ok();
                    } else {
                        // A run killed between the two renames of the fallback switch.
                        fs::rename(e.path(), dest).ok();
                    }
                }
            }
        }
        if dest.exists() && !force && !looks_like_output(dest) {
            return Err(usage(format!(
                "--out {}: exists and does not hold results (no run.json, table.md or parquet files); choose another folder or pass --force to replace it",
                dest.display()
            )));
        }
        let pid = std::process::id();
        let dir = parent.join(format!("{staging_prefix}{pid}"));
        let id = NEXT_ID.fetch_add(1, Ordering::SeqCst);
        let mut flight = in_flight();
        fs::create_dir(&dir).with_context(|| {
            format!(
                "--out {}: cannot write in {}",
                dest.display(),
                parent.display()
            )
        })?;
        flight.push(InFlight {
            id,
            staging: dir.clone(),
            lock: lock.path.clone(),
        });
        drop(flight);
        Ok(Self {
            dir,
            dest: dest.to_path_buf(),
            old: parent.join(format!("{old_prefix}{pid}")),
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

    /// Switches the staged folder in for the destination; returns the destination's files.
    pub fn commit(mut self) -> anyhow::Result<Vec<PathBuf>> {
        let mut names: Vec<_> = fs::read_dir(&self.dir)?
            .map(|e| e.map(|e| e.file_name()))
            .collect::<Result<_, _>>()?;
        names.sort();
        let mut flight = in_flight();
        let old = switch_in(&self.dir, &self.dest, &self.old)?;
        self.committed = true;
        // Until the old contents are gone, a signal removes them instead of the staging.
        match &old {
            Some(o) => flight
                .iter_mut()
                .filter(|f| f.id == self.id)
                .for_each(|f| f.staging = o.clone()),
            None => flight.retain(|f| f.id != self.id),
        }
        drop(flight);
        if let Some(old) = old {
            fs::remove_dir_all(&old).ok();
            in_flight().retain(|f| f.id != self.id);
        }
        Ok(names.into_iter().map(|n| self.dest.join(n)).collect())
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn provenance_metadata_survives_the_stamp() {
        let dir = std::env::temp_dir().join(format!("sosh-stamp-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.parquet");
        write_parquet(&path, vec![Column::new("v".into(), vec![1u32, 2])]).unwrap();
        let meta = vec![("sosh.seed".to_string(), "7".to_string())];
        stamp_parquet_files(&dir, &meta).unwrap();
        let got = parquet_metadata(&path).unwrap();
        assert!(got.contains(&meta[0]), "{got:?}");
        assert_eq!(parquet_columns(&path).unwrap(), (vec!["v".to_string()], 2));
        // Stamping twice gives the same bytes: metadata holds no volatile values.
        let once = std::fs::read(&path).unwrap();
        stamp_parquet_files(&dir, &meta).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), once);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn provenance_writes_every_config_and_keeps_volatile_values_out_of_parquet() {
        let dir = std::env::temp_dir().join(format!("sosh-prov-{}", std::process::id()));
        std::fs::remove_dir_all(&dir).ok();
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.parquet");
        write_parquet(&path, vec![Column::new("v".into(), vec![1u32])]).unwrap();
        let mut prov = Provenance {
            configs: vec![
                ("sweep.toml".into(), "base = \"base.toml\"\n".into()),
                ("base.toml".into(), "seed = 3\n".into()),
            ],
            config_path: PathBuf::from("configs/s.toml"),
            seed: Some(3),
            trials: None,
            extra: vec![("points", serde_json::Value::from(2))],
            timings: vec![("simulate", 1.5)],
        };
        prov.write(&dir).unwrap();
        assert_eq!(
            std::fs::read_to_string(dir.join("base.toml")).unwrap(),
            "seed = 3\n"
        );
        let meta = parquet_metadata(&path).unwrap();
        let keys: Vec<&str> = meta
            .iter()
            .map(|(k, _)| k.as_str())
            .filter(|k| k.starts_with("sosh."))
            .collect();
        assert_eq!(
            keys,
            ["sosh.version", "sosh.seed", "sosh.sweep", "sosh.base"]
        );
        let run: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).unwrap()).unwrap();
        assert_eq!(run["points"], 2);
        assert_eq!(run["trials"], serde_json::Value::Null);
        assert_eq!(run["timings_s"]["simulate"], 1.5);
        // Other timings, same parquet bytes.
        let once = std::fs::read(&path).unwrap();
        prov.timings = vec![("simulate", 9.0)];
        prov.write(&dir).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), once);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn staging_replaces_the_whole_folder_or_nothing() {
        let dir = std::env::temp_dir().join(format!("sosh-swap-{}", std::process::id()));
        std::fs::remove_dir_all(&dir).ok();
        let dest = dir.join("out");
        std::fs::create_dir_all(&dest).unwrap();
        std::fs::write(dest.join("table.md"), "old").unwrap();
        std::fs::write(dest.join("other.parquet"), "old").unwrap();
        // A dead run's staging folder is removed.
        std::fs::create_dir_all(dir.join(".out.staging-999999999")).unwrap();
        let st = Staging::new(&dest).unwrap();
        assert!(!dir.join(".out.staging-999999999").exists());
        // Locked: a second writer fails at once.
        let err = Staging::new(&dest).err().unwrap().to_string();
        assert!(err.contains("another run"), "{err}");
        std::fs::write(st.path("table.md"), "new").unwrap();
        drop(st);
        assert_eq!(
            std::fs::read_to_string(dest.join("table.md")).unwrap(),
            "old"
        );
        let st = Staging::new(&dest).unwrap();
        std::fs::write(st.path("table.md"), "new").unwrap();
        let written = st.commit().unwrap();
        assert_eq!(written, [dest.join("table.md")]);
        assert_eq!(
            std::fs::read_to_string(dest.join("table.md")).unwrap(),
            "new"
        );
        assert!(!dest.join("other.parquet").exists());
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["out"]);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn non_finite_values_are_written_as_null() {
        let dir = std::env::temp_dir().join(format!("sosh-export-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.parquet");
        write_parquet(
            &path,
            vec![Column::new(
                "v".into(),
                vec![1.0, f64::NAN, 3.0, f64::INFINITY, f64::NEG_INFINITY, -0.5],
            )],
        )
        .unwrap();
        let df = ParquetReader::new(fs::File::open(&path).unwrap())
            .finish()
            .unwrap();
        let v: Vec<Option<f64>> = df.column("v").unwrap().f64().unwrap().iter().collect();
        assert_eq!(v, [Some(1.0), None, Some(3.0), None, None, Some(-0.5)]);
        std::fs::remove_dir_all(&dir).ok();
    }
}
