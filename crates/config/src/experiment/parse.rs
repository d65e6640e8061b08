//! TOML parsing with one-line messages that name the key.

use super::*;

/// Tables with a `kind` tag are buffered by serde, so a type error inside one is reported at
/// the table. Finds the one field of that table whose value the message describes
/// (`invalid type: string "a", expected f64`), if it is unambiguous.
pub(super) fn mistyped_field(root: &toml::Value, path: &str, message: &str) -> Option<String> {
    let found = message
        .strip_prefix("invalid type: ")?
        .split(", expected")
        .next()?;
    let describes = |v: &toml::Value| match v {
        toml::Value::String(x) => found == format!("string \"{x}\""),
        toml::Value::Integer(x) => found == format!("integer \"{x}\""),
        toml::Value::Float(x) => found == format!("floating point \"{x}\""),
        toml::Value::Boolean(x) => found == format!("boolean \"{x}\""),
        toml::Value::Array(_) => found == "sequence",
        toml::Value::Table(_) => found == "map",
        toml::Value::Datetime(_) => false,
    };
    unique_field(root, path, describes)
}

/// The field of the table at `path` holding the unknown value of an `unknown variant "x"`
/// message, when exactly one string field (other than the tag `kind`) holds it.
pub(super) fn unknown_variant_field(
    root: &toml::Value,
    path: &str,
    message: &str,
) -> Option<String> {
    let value = message
        .strip_prefix("unknown variant \"")?
        .split('"')
        .next()?;
    let field = unique_field(root, path, |v| v.as_str() == Some(value))?;
    (field != "kind").then_some(field)
}

/// The one field of the table at `path` (dotted, with `[i]` indices) whose value matches.
pub(super) fn unique_field(
    root: &toml::Value,
    path: &str,
    matches: impl Fn(&toml::Value) -> bool,
) -> Option<String> {
    let node = node_at(root, path)?;
    let mut hits = node.as_table()?.iter().filter(|(_, v)| matches(v));
    match (hits.next(), hits.next()) {
        (Some((k, _)), None) => Some(k.clone()),
        _ => None,
    }
}

/// The value at a serde path (dotted, with `[i]` indices).
pub(super) fn node_at<'a>(root: &'a toml::Value, path: &str) -> Option<&'a toml::Value> {
    let mut node = root;
    for segment in path.split('.') {
        let (name, index) = match segment.split_once('[') {
            Some((n, i)) => (n, i.trim_end_matches(']').parse::<usize>().ok()),
            None => (segment, None),
        };
        node = node.get(name)?;
        if let Some(i) = index {
            node = node.get(i)?;
        }
    }
    Some(node)
}

/// Parses TOML text into a table; a syntax error names its line and column (key `toml`).
pub fn parse_table(s: &str) -> Result<toml::Table, ConfigError> {
    s.parse::<toml::Table>().map_err(|e| {
        let message = tidy_serde_message(e.message());
        match e.span() {
            Some(span) => {
                let (line, column) = line_column(s, span.start);
                // The text at the error, e.g. the key of "duplicate key".
                let near = s
                    .get(span)
                    .map(str::trim)
                    .filter(|t| !t.is_empty() && !t.contains('\n') && t.len() <= 60)
                    .map_or(String::new(), |t| format!(" at \"{t}\""));
                ConfigError::with_kind(
                    "toml",
                    ConfigErrorKind::Syntax {
                        line: Some(line),
                        column: Some(column),
                        message: format!("{message}{near}"),
                    },
                )
            }
            None => ConfigError::with_kind(
                "toml",
                ConfigErrorKind::Syntax {
                    line: None,
                    column: None,
                    message,
                },
            ),
        }
    })
}

/// serde's message without backticks, newlines or the trailing key toml repeats.
pub fn tidy_message(m: &str) -> String {
    tidy_serde_message(m)
}

/// 1-based line and column (in characters) of byte offset `at` of `text`.
pub(super) fn line_column(text: &str, at: usize) -> (usize, usize) {
    let at = at.min(text.len());
    let before = text.get(..at).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// serde ignores the other keys of a table whose `kind` selects a variant without fields
/// (`kind = "none"`), so they are rejected here, as in every other table.
pub(super) fn reject_keys_of_bare_kinds(value: &toml::Value) -> Result<(), ConfigError> {
    let Some(methods) = value.get("method").and_then(toml::Value::as_array) else {
        return Ok(());
    };
    for (i, m) in methods.iter().enumerate() {
        let Some(t) = m.as_table() else { continue };
        if t.get("kind").and_then(toml::Value::as_str) == Some("none")
            && let Some(extra) = t.keys().find(|k| *k != "kind")
        {
            return Err(ConfigError::new(
                format!("method[{i}].{extra}"),
                format!("unknown field \"{extra}\": kind = \"none\" takes no other keys"),
            ));
        }
    }
    Ok(())
}

/// serde's messages quote with backticks; configs are TOML, so use plain quotes.
pub(super) fn tidy_serde_message(m: &str) -> String {
    let m = m.replace('`', "\"").replace('\n', " ");
    let m = m.trim_end();
    // toml repeats the key at the end (`... in "seed"`); the key already leads the message.
    match m.rfind(" in \"") {
        Some(i) if m.ends_with('"') => m[..i].to_string(),
        _ => m.to_string(),
    }
}
