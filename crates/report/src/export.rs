//! Output files: parquet tables with provenance metadata, and provenance of output folders
//! (the folders themselves, staging and the manifest are in [`crate::folder`], re-exported
//! here).

use std::fs;
use std::path::{Path, PathBuf};

pub use crate::folder::{
    MANIFEST_FILE, StagedFile, Staging, UsageError, abort_in_flight_and_exit, interrupted,
};

use anyhow::Context;
use polars::prelude::{
    Column, DataFrame, DataType, Float64Chunked, IntoColumn, KeyValueMetadata, ParquetReader,
    ParquetWriter, PolarsResult, SerReader,
};
use sosh_config::files::{JsonValue, RunRecord};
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

/// How many files in `dir` (or below it) the git checkout holding `dir` tracks and that are
/// present there: a committed result. Outside a git checkout, without git, or for a folder
/// of untracked files it is 0 (such files are protected by the output folder's manifest
/// instead). Git's own environment (`GIT_DIR`, `GIT_WORK_TREE`, `GIT_INDEX_FILE`) is not
/// passed on: it would make git answer for another repository.
pub fn tracked_files(dir: &Path) -> usize {
    if !dir.is_dir() {
        return 0;
    }
    let Some(out) = std::process::Command::new("git")
        .arg("-C")
        .arg(dir)
        .args(["ls-files", "-z", "--", "."])
        .env_remove("GIT_DIR")
        .env_remove("GIT_WORK_TREE")
        .env_remove("GIT_INDEX_FILE")
        .stdin(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .output()
        .ok()
        .filter(|o| o.status.success())
    else {
        return 0;
    };
    out.stdout
        .split(|&b| b == 0)
        .filter(|p| !p.is_empty())
        .filter(|p| dir.join(String::from_utf8_lossy(p).as_ref()).is_file())
        .count()
}

/// Whether `dir` holds a committed result (see [`tracked_files`]).
pub fn holds_committed_files(dir: &Path) -> bool {
    tracked_files(dir) > 0
}

/// The command line as `run.json` records it: the program named `sosh` (whether it ran as the
/// installed binary, as `cargo xtask` or from a build folder), then its arguments.
pub fn command_line() -> Vec<String> {
    std::iter::once("sosh".to_string())
        .chain(
            std::env::args_os()
                .skip(1)
                .map(|a| a.to_string_lossy().into_owned()),
        )
        .collect()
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
    pub extra: Vec<(&'static str, JsonValue)>,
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
        let finished = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        let record = RunRecord {
            version: env!("CARGO_PKG_VERSION").into(),
            git: git_commit(),
            command: command_line(),
            config_path: self.config_path.display().to_string(),
            configs: self.configs.iter().map(|(n, _)| n.clone()).collect(),
            seed: self.seed,
            trials: self.trials,
            threads: rayon::current_num_threads(),
            finished_unix_s: finished,
            timings: self
                .timings
                .iter()
                .map(|(k, v)| ((*k).into(), *v))
                .collect(),
            extra: self
                .extra
                .iter()
                .map(|(k, v)| ((*k).into(), v.clone()))
                .collect(),
        };
        fs::write(dir.join("run.json"), record.to_json()).context("writing run.json")?;
        stamp_parquet_files(dir, &self.parquet_metadata())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Only files git tracks make a committed result; a folder outside any checkout, or of
    /// untracked files, is not one.
    #[test]
    fn committed_results_are_the_files_git_tracks() {
        let git = |dir: &Path, args: &[&str]| {
            let ok = std::process::Command::new("git")
                .arg("-C")
                .arg(dir)
                .args(args)
                .env_remove("GIT_DIR")
                .env_remove("GIT_WORK_TREE")
                .env_remove("GIT_INDEX_FILE")
                .output()
                .expect("git runs")
                .status
                .success();
            assert!(ok, "git {args:?}");
        };
        let root = std::env::temp_dir().join(format!("sosh-tracked-{}", std::process::id()));
        std::fs::remove_dir_all(&root).ok();
        let outside = root.join("outside");
        std::fs::create_dir_all(&outside).unwrap();
        std::fs::write(outside.join("table.md"), "x").unwrap();
        assert_eq!(tracked_files(&outside), 0);
        assert!(!holds_committed_files(&outside));
        assert_eq!(tracked_files(&root.join("missing")), 0);

        let repo = root.join("repo");
        let out = repo.join("results").join("x");
        std::fs::create_dir_all(&out).unwrap();
        git(&repo, &["init", "-q"]);
        std::fs::write(out.join("table.md"), "x").unwrap();
        std::fs::write(out.join("summary.parquet"), "y").unwrap();
        assert_eq!(tracked_files(&out), 0, "untracked files are not committed");
        git(&repo, &["add", "results/x/table.md"]);
        assert_eq!(tracked_files(&out), 1);
        assert!(holds_committed_files(&out));
        assert_eq!(tracked_files(&repo), 1, "files below the folder count");
        // A tracked file deleted from the folder is not there to protect.
        std::fs::remove_file(out.join("table.md")).unwrap();
        assert_eq!(tracked_files(&out), 0);
        std::fs::remove_dir_all(&root).ok();
    }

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
            extra: vec![("points", JsonValue::from(2))],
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
        let run: JsonValue =
            serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).unwrap()).unwrap();
        assert_eq!(run["points"], 2);
        assert_eq!(run["trials"], JsonValue::Null);
        assert_eq!(run["timings_s"]["simulate"], 1.5);
        // Other timings, same parquet bytes.
        let once = std::fs::read(&path).unwrap();
        prov.timings = vec![("simulate", 9.0)];
        prov.write(&dir).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), once);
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
