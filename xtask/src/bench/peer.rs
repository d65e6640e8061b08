//! The NumPy peer: the same workloads written as vectorised NumPy, run in a child Python.

use super::*;

pub(super) struct Peer {
    pub(super) python: Option<PathBuf>,
    pub(super) script: PathBuf,
}

impl Peer {
    pub(super) fn find(disabled: bool) -> Self {
        let script = PathBuf::from("bench/numpy_peer.py");
        let python = (!disabled && script.exists())
            .then(|| {
                Command::new("python3")
                    .args(["-c", "import numpy"])
                    .output()
                    .ok()
                    .filter(|o| o.status.success())
                    .map(|_| PathBuf::from("python3"))
            })
            .flatten();
        if python.is_none() && !disabled {
            sosh_cli::say!(
                "note: NumPy peer skipped (needs python3 with numpy: `pip install -r bench/requirements.txt`)"
            );
        }
        Self { python, script }
    }

    /// Seconds per method of the peer on a workload, or `None` when skipped.
    pub(super) fn run(&self, args: &[String]) -> Result<Option<Vec<(String, f64, f64)>>> {
        let Some(py) = &self.python else {
            return Ok(None);
        };
        let out = Command::new(py)
            .arg(&self.script)
            .args(args)
            .output()
            .context("running the NumPy peer")?;
        if !out.status.success() {
            bail!(
                "NumPy peer failed: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        let mut rows = Vec::new();
        for line in String::from_utf8_lossy(&out.stdout).lines() {
            let v: serde_json::Value = serde_json::from_str(line).context("peer output")?;
            rows.push((
                v["method"].as_str().unwrap_or("?").to_string(),
                v["seconds"].as_f64().unwrap_or(f64::NAN),
                v["edge_updates"].as_f64().unwrap_or(f64::NAN),
            ));
        }
        Ok(Some(rows))
    }
}
