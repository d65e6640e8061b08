//! Reading a config: TOML text into the spec types, with key paths in errors, and the
//! defaults that depend on other keys written out.

use super::*;

impl ExperimentConfig {
    /// Parses TOML text.
    pub fn from_toml_str(s: &str) -> Result<ExperimentConfig, ConfigError> {
        let value = parse_table(s).map(toml::Value::Table)?;
        // No copy of the parsed text is kept: an error parses it again to find its key.
        Self::deserialize(value, || {
            parse_table(s).map_or(toml::Value::Boolean(false), toml::Value::Table)
        })
    }

    /// Deserializes an already parsed TOML value (used by sweeps that edit the value).
    pub fn from_value(value: toml::Value) -> Result<ExperimentConfig, ConfigError> {
        let copy = value.clone();
        Self::deserialize(value, || copy)
    }

    /// Deserializes `value`; `again` gives the same value to name the key of an error.
    pub(super) fn deserialize(
        value: toml::Value,
        again: impl FnOnce() -> toml::Value,
    ) -> Result<ExperimentConfig, ConfigError> {
        reject_keys_of_bare_kinds(&value)?;
        serde_path_to_error::deserialize(value).map_err(|e| {
            let value = again();
            let path = e.path().to_string();
            let message = tidy_serde_message(&e.inner().to_string());
            let key =
                if message.starts_with("unknown variant") && path != "." && !path.ends_with("kind")
                {
                    // Inside a tagged table the path stops at the table: the unknown value is
                    // the one field holding it (e.g. `variant`), else the tag.
                    if node_at(&value, &path).is_some_and(|v| v.is_str()) {
                        path
                    } else {
                        let field = unknown_variant_field(&value, &path, &message);
                        format!("{path}.{}", field.as_deref().unwrap_or("kind"))
                    }
                } else if path == "." {
                    "config".to_string()
                } else if let Some(field) = mistyped_field(&value, &path, &message) {
                    format!("{path}.{field}")
                } else {
                    path
                };
            ConfigError::with_kind(
                key,
                ConfigErrorKind::Syntax {
                    line: None,
                    column: None,
                    message,
                },
            )
        })
    }

    /// Reads and parses a TOML file.
    ///
    /// Paths inside the config (`detection.thresholds`) are relative to the config file's
    /// folder, so a config runs the same from any working directory.
    pub fn load(path: &Path) -> Result<ExperimentConfig, ConfigError> {
        let text = read_input(path)?;
        let mut config = Self::from_toml_str(&text)?;
        config.resolve_paths(path.parent().unwrap_or(Path::new("")));
        Ok(config)
    }

    /// Makes the relative paths inside the config relative to `dir` instead.
    pub fn resolve_paths(&mut self, dir: &Path) {
        if let Some(det) = self.detection.as_mut()
            && det.thresholds != "inline"
            && Path::new(&det.thresholds).is_relative()
            && !dir.as_os_str().is_empty()
        {
            det.thresholds = dir.join(&det.thresholds).display().to_string();
        }
    }

    /// This config with the defaults that depend on other keys written out, so that the
    /// resolved `config.toml` of a run says what ran: the metric steps (which follow
    /// `steps`), the detector's warm-up (raised to the predictor's history length) and a
    /// Taylor predictor's window. Validating it again gives the same experiment.
    pub fn with_defaults_written(mut self) -> Self {
        self.metrics = self.metrics.resolved(self.steps);
        if let Some(d) = self.detection.as_mut()
            && let Ok(predictor) = d.predictor()
        {
            d.warm_up = Some(d.warm_up_for(&predictor));
            if let sosh_detect::Predictor::Taylor(fit) = &predictor {
                d.window = Some(fit.window());
            }
        }
        self
    }
}
