//! Output files: parquet tables and a staging folder so that a failed run leaves nothing behind.

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::Context;
use polars::prelude::{
    Column, DataFrame, DataType, Float64Chunked, IntoColumn, ParquetReader, ParquetWriter,
    PolarsResult, SerReader,
};

/// Writes `columns` as one parquet file. NaN in a float column is written as null, so no
/// reader ever sees NaN as a result (an undefined value is missing, not a number).
pub fn write_parquet(path: &Path, columns: Vec<Column>) -> anyhow::Result<()> {
    let columns = columns
        .into_iter()
        .map(nan_to_null)
        .collect::<PolarsResult<Vec<_>>>()
        .with_context(|| format!("preparing {}", path.display()))?;
    let mut df = DataFrame::new_infer_height(columns)
        .with_context(|| format!("building table for {}", path.display()))?;
    let file = fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    ParquetWriter::new(file)
        .finish(&mut df)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

fn nan_to_null(column: Column) -> PolarsResult<Column> {
    if column.dtype() != &DataType::Float64 {
        return Ok(column);
    }
    let ca = column.f64()?;
    if !ca.iter().any(|v| v.is_some_and(f64::is_nan)) {
        return Ok(column);
    }
    let cleaned: Float64Chunked = ca.iter().map(|v| v.filter(|x| !x.is_nan())).collect();
    Ok(cleaned.with_name(column.name().clone()).into_column())
}

/// Reads a parquet file back and returns its column names and row count.
pub fn parquet_columns(path: &Path) -> anyhow::Result<(Vec<String>, usize)> {
    let file = fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let df = ParquetReader::new(file)
        .finish()
        .with_context(|| format!("reading {}", path.display()))?;
    let names = df
        .get_column_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    Ok((names, df.height()))
}

/// A folder next to the destination where outputs are written first; [`Staging::commit`]
/// moves them into place, and dropping it uncommitted removes everything written.
pub struct Staging {
    dir: PathBuf,
    dest: PathBuf,
    created_dest: bool,
    committed: bool,
}

impl Staging {
    /// Creates `dest/.staging-<pid>`.
    pub fn new(dest: &Path) -> anyhow::Result<Self> {
        let created_dest = !dest.exists();
        fs::create_dir_all(dest).with_context(|| format!("creating {}", dest.display()))?;
        let dir = dest.join(format!(".staging-{}", std::process::id()));
        if dir.exists() {
            fs::remove_dir_all(&dir).ok();
        }
        fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        Ok(Self {
            dir,
            dest: dest.to_path_buf(),
            created_dest,
            committed: false,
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

    /// Moves every staged file into the destination.
    pub fn commit(mut self) -> anyhow::Result<Vec<PathBuf>> {
        let mut moved = Vec::new();
        let mut entries: Vec<_> = fs::read_dir(&self.dir)?.collect::<Result<_, _>>()?;
        entries.sort_by_key(|e| e.file_name());
        for e in entries {
            let to = self.dest.join(e.file_name());
            fs::rename(e.path(), &to).with_context(|| format!("moving {}", to.display()))?;
            moved.push(to);
        }
        fs::remove_dir_all(&self.dir).ok();
        self.committed = true;
        Ok(moved)
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.committed {
            fs::remove_dir_all(&self.dir).ok();
            if self.created_dest {
                fs::remove_dir(&self.dest).ok();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_is_written_as_null() {
        let dir = std::env::temp_dir().join(format!("sosh-export-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.parquet");
        write_parquet(
            &path,
            vec![Column::new("v".into(), vec![1.0, f64::NAN, 3.0])],
        )
        .unwrap();
        let df = ParquetReader::new(fs::File::open(&path).unwrap())
            .finish()
            .unwrap();
        let v: Vec<Option<f64>> = df.column("v").unwrap().f64().unwrap().iter().collect();
        assert_eq!(v, [Some(1.0), None, Some(3.0)]);
        std::fs::remove_dir_all(&dir).ok();
    }
}
