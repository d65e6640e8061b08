//! The config reference: JSON Schemas of the experiment config, the sweep file and the
//! thresholds file, generated from their serde types (doc comments become descriptions), and
//! `docs/config.md` generated from those schemas.
//!
//! The schemas follow JSON Schema draft 7, the draft TOML editors support most widely
//! (Taplo / Even Better TOML read them through `.taplo.toml` or a `#:schema` comment). TOML
//! has no null, so an optional key is simply not required. Besides the standard keywords a
//! property may carry annotations that validators ignore: `x-symbol` (the paper's symbol),
//! `x-unit` and `x-default` (a default that is computed, not a constant).
//!
//! The schemas state what a file may contain on its own: types, names, enumerations and fixed
//! ranges. What depends on other keys (a step at most `steps`, an agent below the number of
//! agents, the resource estimate) is checked when a config is validated and said in the
//! descriptions.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use schemars::Schema;
use schemars::generate::SchemaSettings;
use schemars::transform::{RemoveRefSiblings, Transform};
use serde_json::{Map, Value};

mod markdown;
#[cfg(test)]
mod tests;

pub use markdown::config_markdown;
#[cfg(test)]
use markdown::*;
use markdown::{paragraph, unlink};

/// The command that rewrites every generated file.
pub const REFRESH_COMMAND: &str =
    "SOSH_REFRESH_DOCS=1 cargo test -p sosh-config --test config_reference";

/// The generated files, relative to the workspace root: the reference and the schemas.
pub fn generated_files() -> Vec<(&'static str, String)> {
    vec![
        ("docs/config.md", config_markdown()),
        (
            "docs/schema/config.schema.json",
            schema_text(&config_schema()),
        ),
        (
            "docs/schema/sweep.schema.json",
            schema_text(&sweep_schema()),
        ),
        (
            "docs/schema/thresholds.schema.json",
            schema_text(&thresholds_schema()),
        ),
    ]
}

/// JSON Schema of an experiment config (`configs/paper.toml`).
pub fn config_schema() -> Value {
    schema_for::<crate::ExperimentConfig>()
}

/// JSON Schema of a sweep file (`configs/sweep_kappa.toml`, `configs/gamma_sweep.toml`).
pub fn sweep_schema() -> Value {
    schema_for::<crate::sweep::SweepFile>()
}

/// JSON Schema of a thresholds file (written by `cargo xtask calibrate`).
pub fn thresholds_schema() -> Value {
    schema_for::<crate::spec::ThresholdsFile>()
}

/// A schema as committed: pretty JSON with a trailing newline.
pub fn schema_text(schema: &Value) -> String {
    let mut text = serde_json::to_string_pretty(schema).expect("a schema serializes");
    text.push('\n');
    text
}

/// The draft-7 schema of `T`, without nulls and Rust number formats.
fn schema_for<T: schemars::JsonSchema>() -> Value {
    let root = SchemaSettings::draft07()
        .into_generator()
        .into_root_schema_for::<T>();
    let mut value = root.to_value();
    tidy(&mut value);
    if let Value::Object(o) = &mut value {
        o.insert(
            "$comment".into(),
            Value::String(format!(
                "Generated from the serde types of sosh-sim and sosh-config (docs/config.md is its reference); refresh with `{REFRESH_COMMAND}`."
            )),
        );
    }
    // Merging an optional key's `$ref` into its property gives the `$ref` siblings, which
    // draft 7 ignores: they move into an `allOf` as schemars does for required keys.
    let mut schema = Schema::try_from(value).expect("an object schema");
    RemoveRefSiblings::default().transform(&mut schema);
    schema.to_value()
}

/// Number formats schemars writes for Rust integer and float types; TOML tools know none.
const RUST_FORMATS: &[&str] = &[
    "uint", "uint8", "uint16", "uint32", "uint64", "uint128", "int", "int8", "int16", "int32",
    "int64", "int128", "float", "double",
];

/// Removes what TOML cannot write or tools cannot read, recursively through the subschemas:
/// `null` in types, `anyOf: [X, null]` (an `Option`: X itself, not required), `default: null`
/// and the Rust number formats.
fn tidy(schema: &mut Value) {
    let Value::Object(o) = schema else { return };
    for (key, value) in o.iter_mut() {
        match key.as_str() {
            "properties" | "definitions" => {
                if let Value::Object(map) = value {
                    map.values_mut().for_each(tidy);
                }
            }
            "allOf" | "anyOf" | "oneOf" => {
                if let Value::Array(list) = value {
                    list.iter_mut().for_each(tidy);
                }
            }
            "items" | "additionalProperties" | "not" | "if" | "then" | "else" => tidy(value),
            _ => {}
        }
    }
    if let Some(Value::Array(types)) = o.get_mut("type") {
        types.retain(|t| t != "null");
        if types.len() == 1 {
            let only = types.remove(0);
            o.insert("type".into(), only);
        }
    }
    let is_null = |v: &Value| v.get("type").is_some_and(|t| t == "null");
    if let Some(Value::Array(any)) = o.get("anyOf")
        && any.len() == 2
        && any.iter().any(is_null)
    {
        let kept = any.iter().find(|v| !is_null(v)).cloned();
        o.remove("anyOf");
        if let Some(Value::Object(inner)) = kept {
            for (k, v) in inner {
                o.entry(k).or_insert(v);
            }
        }
    }
    // Doc comments' line breaks are not the text's: one line per paragraph.
    if let Some(Value::String(d)) = o.get_mut("description") {
        let paragraphs: Vec<String> = d.split("\n\n").map(|p| unlink(&paragraph(p))).collect();
        *d = paragraphs.join("\n\n");
    }
    if o.get("default").is_some_and(Value::is_null) {
        o.remove("default");
    }
    if o.get("format")
        .and_then(Value::as_str)
        .is_some_and(|f| RUST_FORMATS.contains(&f))
    {
        o.remove("format");
    }
}
