//! The manifest of an output folder (`sosh-manifest.json`: each file sosh wrote, with its
//! size and BLAKE3 checksum) and the split of a folder's entries into sosh's and the user's.

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

use anyhow::Context;

use super::{MANIFEST_FILE, shorten};

pub(super) use sosh_config::files::{FileSum, OutputManifest as Manifest};

/// The size and checksum of the file at `path`.
pub(super) fn file_sum(path: &Path) -> std::io::Result<FileSum> {
    let mut hasher = blake3::Hasher::new();
    let mut file = fs::File::open(path)?;
    let bytes = std::io::copy(&mut file, &mut hasher)?;
    Ok(FileSum {
        bytes,
        blake3: hasher.finalize().to_hex().to_string(),
    })
}

/// Reading and writing an output folder's manifest.
pub(super) trait ManifestFile: Sized {
    /// The manifest of `dir`, or an empty one when it has none that parses.
    fn read(dir: &Path) -> Self;
    /// The manifest of the regular files directly in `dir` (sub-folders are not outputs).
    fn of_dir(dir: &Path) -> anyhow::Result<Self>;
    /// Writes it to `path`.
    fn write(&self, path: &Path) -> anyhow::Result<()>;
}

impl ManifestFile for Manifest {
    fn read(dir: &Path) -> Self {
        let path = dir.join(MANIFEST_FILE);
        match fs::symlink_metadata(&path) {
            Ok(m) if m.is_file() && m.len() <= sosh_config::MAX_INPUT_BYTES => {}
            _ => return Self::default(),
        }
        fs::read_to_string(&path)
            .ok()
            .and_then(|t| Self::parse(&t))
            .unwrap_or_default()
    }

    fn of_dir(dir: &Path) -> anyhow::Result<Self> {
        let mut files = BTreeMap::new();
        for e in fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
            let e = e.with_context(|| format!("reading {}", dir.display()))?;
            let name = e.file_name().to_string_lossy().into_owned();
            if name == MANIFEST_FILE {
                continue;
            }
            anyhow::ensure!(
                e.file_type()?.is_file(),
                "{}: outputs are files, found {name}",
                dir.display()
            );
            let sum = file_sum(&e.path()).with_context(|| format!("reading {name}"))?;
            files.insert(name, vec![sum]);
        }
        Ok(Self::new(files))
    }

    fn write(&self, path: &Path) -> anyhow::Result<()> {
        fs::write(path, self.to_json()).with_context(|| format!("writing {}", path.display()))
    }
}

/// Why an entry of an output folder is not sosh's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Foreign {
    /// Not in the manifest.
    Unlisted,
    /// Listed, but changed since sosh wrote it.
    Changed,
    /// A folder, a symlink or another non-file.
    NotAFile,
}

/// The entries of an existing output folder, split into sosh's files and the user's.
#[derive(Debug, Default)]
pub(super) struct Contents {
    pub(super) manifest: Manifest,
    pub(super) ours: Vec<String>,
    pub(super) foreign: Vec<(String, Foreign)>,
}

impl Contents {
    pub(super) fn of(dir: &Path) -> anyhow::Result<Self> {
        let manifest = Manifest::read(dir);
        let mut contents = Contents::default();
        let mut entries: Vec<_> = fs::read_dir(dir)
            .with_context(|| format!("reading {}", dir.display()))?
            .collect::<Result<_, _>>()
            .with_context(|| format!("reading {}", dir.display()))?;
        entries.sort_by_key(|e| e.file_name());
        for e in entries {
            let name = e.file_name().to_string_lossy().into_owned();
            let is_file = e.file_type().is_ok_and(|t| t.is_file());
            if name == MANIFEST_FILE && is_file {
                continue;
            }
            let verdict = match manifest.files.get(&name) {
                _ if !is_file => Some(Foreign::NotAFile),
                None => Some(Foreign::Unlisted),
                Some(sums) => match file_sum(&e.path()) {
                    Ok(sum) if sums.contains(&sum) => None,
                    _ => Some(Foreign::Changed),
                },
            };
            match verdict {
                None => contents.ours.push(name),
                Some(why) => contents.foreign.push((name, why)),
            }
        }
        contents.manifest = manifest;
        Ok(contents)
    }

    /// The user's entries as a short list for a message.
    pub(super) fn foreign_list(&self) -> String {
        let shown: Vec<String> = self
            .foreign
            .iter()
            .take(5)
            .map(|(n, why)| {
                let n = shorten(n);
                match why {
                    Foreign::Unlisted => n,
                    Foreign::Changed => format!("{n} (changed since sosh wrote it)"),
                    Foreign::NotAFile => format!("{n}/"),
                }
            })
            .collect();
        let more = self.foreign.len().saturating_sub(shown.len());
        if more > 0 {
            format!("{} and {more} more", shown.join(", "))
        } else {
            shown.join(", ")
        }
    }

    /// Removes sosh's files listed in `self` from `dir`, then `dir` itself if it is empty.
    pub(super) fn remove_ours(&self, dir: &Path) {
        for name in &self.ours {
            fs::remove_file(dir.join(name)).ok();
        }
        let manifest = dir.join(MANIFEST_FILE);
        if fs::symlink_metadata(&manifest).is_ok_and(|m| m.is_file()) {
            fs::remove_file(manifest).ok();
        }
        fs::remove_dir(dir).ok();
    }
}
