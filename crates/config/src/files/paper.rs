//! The paper's Table I as a reference table (`configs/table1.toml`): per row the four
//! metrics, `T1 = "none"` when the level is never reached.

use std::collections::BTreeMap;

use crate::spec::{ConfigError, Metric};
use serde::Deserialize;

/// One row of the paper's Table I.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PaperRow {
    #[serde(rename = "V100")]
    v100: f64,
    #[serde(rename = "Vinf")]
    vinf: f64,
    #[serde(rename = "AUC")]
    auc: f64,
    #[serde(rename = "T1")]
    t1: toml::Value,
}

impl PaperRow {
    /// Values in [`Metric::CURVE`] order; `T1 = "none"` is +∞ (never reached).
    fn values(&self) -> Result<[f64; 4], String> {
        let t1 = match &self.t1 {
            toml::Value::Integer(i) if *i >= 0 => *i as f64,
            toml::Value::String(s) if s == "none" => f64::INFINITY,
            other => return Err(format!("expected an integer >= 0 or \"none\", got {other}")),
        };
        Ok([self.v100, self.vinf, self.auc, t1])
    }
}

/// The rows of a reference table by name, in [`Metric::CURVE`] order, with errors naming
/// `name` (the file) and the key: TOML syntax errors with their line and column, then per
/// row its schema and finite values, e.g. `table1.toml: sosh.AUC: must be finite, got inf`.
pub fn parse_paper_table(
    text: &str,
    name: &str,
) -> Result<BTreeMap<String, [f64; 4]>, ConfigError> {
    let table = crate::experiment::parse_table(text)
        .map_err(|e| ConfigError::with_kind(name, e.kind().clone()))?;
    let mut rows = BTreeMap::new();
    for (k, v) in table {
        let key = |field: &str| format!("{name}: {k}{field}");
        let row: PaperRow = v.try_into().map_err(|e: toml::de::Error| {
            ConfigError::new(key(""), crate::experiment::tidy_message(e.message()))
        })?;
        let values = row.values().map_err(|e| ConfigError::new(key(".T1"), e))?;
        for (metric, v) in Metric::CURVE.into_iter().zip(values) {
            // T1 = "none" is the one infinity, and it is written as a string.
            if !(v.is_finite() || (metric == Metric::T1 && v == f64::INFINITY)) {
                return Err(ConfigError::new(
                    key(&format!(".{metric}")),
                    format!("must be finite, got {v}"),
                ));
            }
        }
        rows.insert(k, values);
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_rows_and_names_the_key_at_fault() {
        let rows = parse_paper_table(
            "[none]\nV100 = 1.5\nVinf = 1.44\nAUC = 300.0\nT1 = \"none\"\n",
            "t",
        )
        .unwrap();
        assert_eq!(rows["none"], [1.5, 1.44, 300.0, f64::INFINITY]);
        let e = parse_paper_table("[a]\nV100 = 1.0\nVinf = 1.0\nAUC = inf\nT1 = 3\n", "t");
        assert_eq!(
            e.unwrap_err().to_string(),
            "t: a.AUC: must be finite, got inf"
        );
        let e = parse_paper_table("[a]\nV100 = 1.0\nVinf = 1.0\nAUC = 1.0\nT1 = -1\n", "t");
        assert!(e.unwrap_err().to_string().starts_with("t: a.T1: expected"));
    }
}
