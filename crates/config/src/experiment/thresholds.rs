//! Reading a thresholds file: TOML text into a checked [`ThresholdsFile`], errors naming the
//! file and its field.

use super::*;

impl ThresholdsFile {
    /// Reads and checks a thresholds file (at most [`crate::spec::MAX_INPUT_BYTES`], see
    /// [`crate::spec::read_input`]). A file that cannot be read is an error of
    /// `detection.thresholds`; a bad value names the file and its field, e.g.
    /// `th.toml: link[3].std`, and so does TOML that does not parse (with its line and
    /// column) or does not fit the schema.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        let text = crate::spec::read_input(path).map_err(|e| {
            ConfigError::new("detection.thresholds", format!("{file}: {}", e.message()))
        })?;
        let table = parse_table(&text)
            .map_err(|e| ConfigError::with_kind(file.clone(), e.kind().clone()))?;
        let parsed: Self =
            serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
                let at = e.path().to_string();
                let key = if at == "." {
                    file.clone()
                } else {
                    format!("{file}: {at}")
                };
                ConfigError::new(key, tidy_message(&e.inner().to_string()))
            })?;
        parsed.check(&file)?;
        Ok(parsed)
    }
}

#[cfg(test)]
mod tests;
