//! `run.json`: how an output folder was made (tool version, git commit, command line, seed,
//! timings).

/// A JSON value, for the entries of `run.json` a command adds ([`RunRecord::extra`]).
pub use serde_json::Value as JsonValue;

/// The contents of `run.json`.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    /// The tool's version.
    pub version: String,
    /// The git commit of the checkout and whether its tree had changes, if known.
    pub git: Option<(String, bool)>,
    /// The command line, program name first.
    pub command: Vec<String>,
    /// The input given on the command line.
    pub config_path: String,
    /// The config files written into the folder.
    pub configs: Vec<String>,
    /// Master seed, if one applies to everything in the folder.
    pub seed: Option<u64>,
    /// Monte Carlo trials, if one count applies to everything in the folder.
    pub trials: Option<usize>,
    /// Worker threads.
    pub threads: usize,
    /// When the run finished, seconds since the Unix epoch.
    pub finished_unix_s: u64,
    /// Wall-clock seconds per phase.
    pub timings: Vec<(String, f64)>,
    /// Further entries, added at the top level (replacing a standard one of the same name).
    pub extra: Vec<(String, JsonValue)>,
}

impl RunRecord {
    /// The file's text: one object, keys in alphabetical order, ending in a newline.
    pub fn to_json(&self) -> String {
        let (commit, dirty) = match &self.git {
            Some((c, d)) => (JsonValue::from(c.clone()), JsonValue::from(*d)),
            None => (JsonValue::Null, JsonValue::Null),
        };
        let timings: serde_json::Map<String, JsonValue> = self
            .timings
            .iter()
            .map(|(k, v)| (k.clone(), JsonValue::from(*v)))
            .collect();
        let mut run = serde_json::json!({
            "tool": "sosh",
            "version": self.version,
            "git_commit": commit,
            "git_dirty": dirty,
            "command": self.command,
            "config_path": self.config_path,
            "configs": self.configs,
            "seed": self.seed,
            "trials": self.trials,
            "threads": self.threads,
            "finished_unix_s": self.finished_unix_s,
            "timings_s": timings,
        });
        if let Some(obj) = run.as_object_mut() {
            for (k, v) in &self.extra {
                obj.insert(k.clone(), v.clone());
            }
        }
        serde_json::to_string_pretty(&run).expect("a JSON value serializes") + "\n"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_every_entry_and_the_extras() {
        let record = RunRecord {
            version: "1.2.3".into(),
            git: None,
            command: vec!["sosh".into(), "run".into()],
            config_path: "c.toml".into(),
            configs: vec!["config.toml".into()],
            seed: Some(7),
            trials: None,
            threads: 2,
            finished_unix_s: 5,
            timings: vec![("simulate".into(), 0.5)],
            extra: vec![("points".into(), JsonValue::from(3))],
        };
        let v: JsonValue = serde_json::from_str(&record.to_json()).unwrap();
        assert_eq!(v["tool"], "sosh");
        assert_eq!(v["git_commit"], JsonValue::Null);
        assert_eq!(v["seed"], 7);
        assert_eq!(v["trials"], JsonValue::Null);
        assert_eq!(v["timings_s"]["simulate"], 0.5);
        assert_eq!(v["points"], 3);
        assert_eq!(v["command"][1], "run");
    }
}
