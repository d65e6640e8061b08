//! `sosh-manifest.json`: the files sosh wrote into an output folder, with their sizes and
//! BLAKE3 checksums.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// The `format` of `sosh-manifest.json`.
const OUTPUT_FORMAT: &str = "sosh-output/1";

/// What sosh wrote into an output folder.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputManifest {
    format: String,
    /// File name → accepted checksums (more than one only while files are being replaced
    /// one by one beside user files, so an interrupted replacement still recognises both).
    pub files: BTreeMap<String, Vec<FileSum>>,
}

/// A file's size and checksum.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileSum {
    /// Size in bytes.
    pub bytes: u64,
    /// BLAKE3 checksum, lowercase hex.
    pub blake3: String,
}

impl Default for OutputManifest {
    fn default() -> Self {
        Self::new(BTreeMap::new())
    }
}

impl OutputManifest {
    /// The manifest listing `files`.
    pub fn new(files: BTreeMap<String, Vec<FileSum>>) -> Self {
        Self {
            format: OUTPUT_FORMAT.into(),
            files,
        }
    }

    /// The manifest in `text`, `None` unless it parses and has this version's format (a
    /// folder without a readable manifest holds nothing sosh can vouch for).
    pub fn parse(text: &str) -> Option<Self> {
        serde_json::from_str::<Self>(text)
            .ok()
            .filter(|m| m.format == OUTPUT_FORMAT)
    }

    /// The file's text, ending in a newline.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a manifest serializes") + "\n"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_refuses_other_formats() {
        let sum = FileSum {
            bytes: 3,
            blake3: "ab".into(),
        };
        let m = OutputManifest::new(BTreeMap::from([("a.md".to_string(), vec![sum])]));
        assert_eq!(OutputManifest::parse(&m.to_json()), Some(m.clone()));
        let other = m.to_json().replace("sosh-output/1", "sosh-output/2");
        assert_eq!(OutputManifest::parse(&other), None);
        assert_eq!(
            OutputManifest::parse("{\"format\": \"sosh-output/1\"}"),
            None
        );
    }
}
