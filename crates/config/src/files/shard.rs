//! `shard.json`: what a shard of an experiment sweep holds (the sweep and base texts and its
//! slices of the plan), read with errors that name the file and the field.

use crate::spec::ConfigError;
use serde::{Deserialize, Serialize};

/// The `format` of `shard.json`.
pub const SHARD_FORMAT: &str = "sosh-sweep-shard/1";

/// `shard.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShardManifest {
    /// [`SHARD_FORMAT`].
    pub format: String,
    /// The sweep's name.
    pub name: String,
    /// Index of the shard.
    pub shard: usize,
    /// Number of shards.
    pub count: usize,
    /// Sweep file text.
    pub sweep: String,
    /// Base config text.
    pub base: String,
    /// `[point, first trial, end trial)` slices.
    pub units: Vec<[usize; 3]>,
    /// The sweep's default output folder as the sharded run resolved it (its `output`,
    /// relative to the sweep file, else `results/<name>`), as seen from the folder it ran in:
    /// a merge into it refreshes the pages that quote it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub output: Option<String>,
}

/// An error about `field` of the file `file`: `file: field: reason`.
fn bad(file: &str, field: &str, reason: impl Into<String>) -> ConfigError {
    if field.is_empty() {
        ConfigError::new(file, reason)
    } else {
        ConfigError::new(format!("{file}: {field}"), reason)
    }
}

impl ShardManifest {
    /// The file's text.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a manifest serializes")
    }

    /// Parses the text of the file `file` (named in errors) and checks the fields that do
    /// not need the sweep: the format, a one-line name, `count >= 1`, `shard < count`.
    pub fn parse(text: &str, file: &str) -> Result<Self, ConfigError> {
        let mut de = serde_json::Deserializer::from_str(text);
        let m: Self = serde_path_to_error::deserialize(&mut de)
            .map_err(|e| {
                let field = e.path().to_string();
                let field = if field == "." { "" } else { &field };
                bad(
                    file,
                    field,
                    crate::experiment::tidy_message(&e.inner().to_string()),
                )
            })
            .and_then(|m| {
                de.end()
                    .map_err(|e| bad(file, "", e.to_string()))
                    .map(|()| m)
            })?;
        if m.format != SHARD_FORMAT {
            return Err(bad(
                file,
                "format",
                format!("expected {SHARD_FORMAT:?}, got {:?}", m.format),
            ));
        }
        if m.name.is_empty() || m.name.chars().any(char::is_control) {
            return Err(bad(
                file,
                "name",
                format!("must be a non-empty line, got {:?}", m.name),
            ));
        }
        if m.count == 0 {
            return Err(bad(file, "count", "must be >= 1, got 0"));
        }
        if m.shard >= m.count {
            return Err(bad(
                file,
                "shard",
                format!("must be < count = {}, got {}", m.count, m.shard),
            ));
        }
        Ok(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn manifest() -> ShardManifest {
        ShardManifest {
            format: SHARD_FORMAT.into(),
            name: "s".into(),
            shard: 1,
            count: 2,
            sweep: "x".into(),
            base: "y".into(),
            units: vec![[0, 0, 3]],
            output: None,
        }
    }

    #[test]
    fn round_trips_and_names_the_field_at_fault() {
        let m = manifest();
        assert_eq!(ShardManifest::parse(&m.to_json(), "f").unwrap(), m);
        let bad_shard = m.to_json().replace("\"shard\": 1", "\"shard\": 2");
        let e = ShardManifest::parse(&bad_shard, "f").unwrap_err();
        assert_eq!(e.to_string(), "f: shard: must be < count = 2, got 2");
        let typo = m.to_json().replace("\"count\": 2", "\"count\": \"2\"");
        let e = ShardManifest::parse(&typo, "f").unwrap_err();
        assert!(e.to_string().starts_with("f: count: "), "{e}");
        let e = ShardManifest::parse("{} x", "f").unwrap_err();
        assert!(e.to_string().starts_with("f: "), "{e}");
    }
}
