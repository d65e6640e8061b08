//! `docs/config.md` rendered from the schemas: a section per file, a table per TOML table,
//! each key's type, default, allowed values, unit and the paper's symbol.

use super::*;

/// `docs/config.md`: every key of the experiment config, the sweep file and the thresholds
/// file, rendered from their schemas.
pub fn config_markdown() -> String {
    let mut out = String::new();
    out.push_str(INTRO);
    let parts = [
        (
            "Experiment config",
            "config.schema.json",
            config_schema(),
            EXPERIMENT_TEXT,
            "config",
            &[
                "graph",
                "formation",
                "initial",
                "attack",
                "noise",
                "detection",
                "metrics",
                "trajectories",
                "method",
            ][..],
        ),
        (
            "Sweep file",
            "sweep.schema.json",
            sweep_schema(),
            SWEEP_TEXT,
            "sweep file",
            &["set", "axis", "theory"][..],
        ),
        (
            "Thresholds file",
            "thresholds.schema.json",
            thresholds_schema(),
            THRESHOLDS_TEXT,
            "thresholds file",
            &["in_sample", "link", "agent"][..],
        ),
    ];
    for (title, file, schema, text, what, order) in parts {
        let _ = write!(
            out,
            "\n## {title}\n\n{text}\nSchema: [`docs/schema/{file}`](schema/{file}).\n"
        );
        let mut doc = Doc {
            root: &schema,
            out: String::new(),
            rendered: BTreeMap::new(),
            order,
        };
        doc.object(
            &format!("Top-level keys of a {what}"),
            "",
            false,
            &schema,
            3,
        );
        out.push_str(&doc.out);
    }
    out
}

pub(super) const INTRO: &str = "# Config reference

Every key of the three input files of sosh: the experiment config (`cargo xtask run
configs/paper.toml`), the sweep file (`cargo xtask sweep configs/sweep_kappa.toml`) and the
thresholds file (`cargo xtask calibrate` writes it, `[detection] thresholds = \"<path>\"` reads
it). This page is generated from the JSON Schemas in [`docs/schema/`](schema/), which are
generated from the serde types that read the files (`crates/sim/src/spec/`, `theory.rs`,
`calibrate/`, `crates/config/src/sweep/`), their doc comments becoming the descriptions. After changing
one of them, regenerate both with

```sh
SOSH_REFRESH_DOCS=1 cargo test -p sosh-config --test config_reference
```

(the test fails while a committed file is stale, and checks every file of `configs/` against
its schema).

**In an editor.** [`.taplo.toml`](../.taplo.toml) associates `configs/*.toml` with these
schemas, so Taplo and the editors that use it (Even Better TOML in VS Code, or any editor
running `taplo lsp`) complete keys and values, show the descriptions and mark what the schema
refuses. A file elsewhere can name its schema on its first line:
`#:schema ./docs/schema/config.schema.json` (the path relative to the file).

**Reading the tables.** Keys are written as in TOML; `a.b` is key `b` of table `[a]`.
*required* keys have no default; a key with neither a default nor *required* is optional and
absent unless given (its description says what absence means). Every table refuses keys it
does not list. Every float must be finite (TOML's `inf` and `nan` are refused), and integers
are non-negative unless said otherwise. *Allowed* lists what the schema checks on its own;
constraints between keys (a step at most `steps`, an agent below the number of agents
`N`, ...) are in the descriptions and are checked when the file is loaded, before anything
runs, with an error naming the key (`metrics.v_at: must be <= steps = 200, got 300`). A run's
estimated memory and work are checked too (`--max-memory-gb`, `--max-work`). *Symbol* is the
paper's (`sosh-paper.tex`) where one applies. The paper gives no physical units: *state
units* are those of the agents' states `x_i`, and `Δt` is the time of one step.
";

pub(super) const EXPERIMENT_TEXT: &str =
    "An experiment config describes one experiment: the network, the formation,
initial states, an optional attack, noise and residual detection, the metrics, and the methods
compared on the same trials (`configs/paper.toml` is the paper's). The tables that choose a
family (`[graph]`, `[formation]`, `[[method]]`) have a `kind` key, and the other keys depend
on it.
";

pub(super) const SWEEP_TEXT: &str =
    "A sweep file runs a base experiment config over the Cartesian product of its axes
([sweeps](sweeps.md)). With a `[theory]` table it is a stability sweep instead
(`configs/gamma_sweep.toml`, see [theory](theory.md)): it sweeps the stability analysis of the
base config's network, and its axes may also set `theory.*` keys.
";

pub(super) const THRESHOLDS_TEXT: &str =
    "A thresholds file holds the residual statistics of an attack-free calibration
([detection](detection.md)): one `[[link]]` per directed link and one `[[agent]]` per agent.
An experiment recomputes `δ = max(mean + κ·std, floor)` with its own `κ` and floor, so `delta`
is there for reading only.
";

/// Renders the sections of one schema.
pub(super) struct Doc<'a> {
    root: &'a Value,
    out: String,
    /// Definitions already given a section: the section's heading and anchor.
    rendered: BTreeMap<String, (String, String)>,
    /// Top-level tables in the order of their sections (others follow, alphabetically).
    order: &'a [&'a str],
}

/// A key of a table.
pub(super) struct Key<'a> {
    name: &'a str,
    /// Dotted path from the top level.
    path: String,
    prop: &'a Value,
    /// The resolved schema of the value (of its items for an array).
    def: &'a Value,
    reference: Option<String>,
    array: bool,
}

/// A subsection to render after the current table.
pub(super) struct Pending<'a> {
    heading: String,
    path: String,
    array: bool,
    schema: &'a Value,
}

impl<'a> Doc<'a> {
    /// Follows a `$ref` (or an `allOf` of a single `$ref`) to its definition, with its name.
    fn resolve(&self, schema: &'a Value) -> (&'a Value, Option<String>) {
        let reference = schema.get("$ref").or_else(|| {
            schema
                .get("allOf")
                .and_then(Value::as_array)
                .filter(|a| a.len() == 1)
                .and_then(|a| a[0].get("$ref"))
        });
        match reference.and_then(Value::as_str) {
            Some(r) => {
                let name = r.trim_start_matches("#/definitions/");
                (&self.root["definitions"][name], Some(name.to_string()))
            }
            None => (schema, None),
        }
    }

    /// Whether a resolved schema is a table: an object with properties or a tagged union.
    fn is_table(schema: &Value) -> bool {
        schema.get("properties").is_some() || tagged_variants(schema).is_some()
    }

    /// A section for the table at `path` (`""` for the top level) and its subsections.
    fn object(&mut self, heading: &str, path: &str, array: bool, schema: &'a Value, level: usize) {
        let _ = writeln!(self.out, "\n{} {heading}\n", "#".repeat(level));
        if !path.is_empty()
            && let Some(d) = schema.get("description").and_then(Value::as_str)
        {
            let _ = writeln!(self.out, "{}\n", without_table_prefix(&paragraph(d)));
        }
        if array {
            let _ = writeln!(
                self.out,
                "An array of tables: each `[[{path}]]` (or `{{ ... }}` entry of `{} = [...]`) is one entry.\n",
                last_key(path)
            );
        }
        let Some(variants) = tagged_variants(schema) else {
            self.table(path, schema, level, &[]);
            return;
        };
        let names: Vec<String> = variants
            .iter()
            .map(|v| format!("`{}`", kind_of(v)))
            .collect();
        let _ = writeln!(
            self.out,
            "`kind` (*required*) is one of {}; each has its own keys.",
            names.join(", ")
        );
        for v in variants {
            let _ = writeln!(
                self.out,
                "\n{} `{}` kind = \"{}\"\n",
                "#".repeat((level + 1).min(6)),
                table_name(path, array),
                kind_of(v)
            );
            if let Some(d) = v.get("description").and_then(Value::as_str) {
                let _ = writeln!(self.out, "{}\n", paragraph(d));
            }
            self.table(path, v, level + 1, &["kind"]);
        }
    }

    /// The keys of an object schema, except `skip`.
    fn keys(&self, path: &str, schema: &'a Value, skip: &[&str]) -> Vec<Key<'a>> {
        let Some(props) = schema.get("properties").and_then(Value::as_object) else {
            return Vec::new();
        };
        props
            .iter()
            .filter(|(k, _)| !skip.contains(&k.as_str()))
            .map(|(name, prop)| {
                let array = prop.get("type").and_then(Value::as_str) == Some("array");
                let (def, reference) = self.resolve(if array { &prop["items"] } else { prop });
                Key {
                    name,
                    path: if path.is_empty() {
                        name.clone()
                    } else {
                        format!("{path}.{name}")
                    },
                    prop,
                    def,
                    reference,
                    array,
                }
            })
            .collect()
    }

    /// The key table of an object schema, its value lists, then its subsections.
    fn table(&mut self, path: &str, schema: &'a Value, level: usize, skip: &[&str]) {
        let keys = self.keys(path, schema, skip);
        if keys.is_empty() {
            self.out.push_str("No other keys.\n");
            return;
        }
        let required: Vec<&str> = schema
            .get("required")
            .and_then(Value::as_array)
            .map(|r| r.iter().filter_map(Value::as_str).collect())
            .unwrap_or_default();
        // A section per table not documented yet; keys of one definition share it.
        let mut pending: Vec<Pending<'a>> = Vec::new();
        let mut own: BTreeMap<String, (String, String)> = BTreeMap::new();
        for (i, key) in keys.iter().enumerate() {
            if !Self::is_table(key.def) {
                continue;
            }
            let id = key.reference.clone().unwrap_or_else(|| key.path.clone());
            if self.rendered.contains_key(&id) || own.contains_key(&id) {
                continue;
            }
            let sharing: Vec<String> = keys[i..]
                .iter()
                .filter(|k| k.reference.is_some() && k.reference == key.reference)
                .map(|k| format!("`{}`", table_name(&k.path, k.array)))
                .collect();
            let heading = if sharing.is_empty() {
                format!("`{}`", table_name(&key.path, key.array))
            } else {
                sharing.join(" and ")
            };
            own.insert(id, (heading.clone(), slug(&heading)));
            pending.push(Pending {
                heading,
                path: key.path.clone(),
                array: key.array,
                schema: key.def,
            });
        }
        self.out
            .push_str("| Key | Type | Default | Allowed | Unit | Symbol | Description |\n");
        self.out.push_str("|---|---|---|---|---|---|---|\n");
        let mut values: Vec<(&str, Vec<(String, String)>)> = Vec::new();
        for key in &keys {
            let mut ty = self.type_name(key.prop);
            if Self::is_table(key.def) {
                let id = key.reference.clone().unwrap_or_else(|| key.path.clone());
                let what = if key.array {
                    "array of tables"
                } else {
                    "table"
                };
                ty = match (own.get(&id), self.rendered.get(&id)) {
                    (Some((heading, anchor)), _) => format!("{what}, see [{heading}](#{anchor})"),
                    (None, Some((heading, anchor))) => {
                        format!("{what} with the keys of [{heading}](#{anchor})")
                    }
                    (None, None) => what.to_string(),
                };
            }
            if let Some(list) = enum_values(key.def)
                && list.iter().any(|(_, d)| !d.is_empty())
            {
                values.push((key.name, list));
            }
            let default = if required.contains(&key.name) {
                "*required*".to_string()
            } else if let Some(d) = key.prop.get("default") {
                default_text(d)
            } else if let Some(d) = key.prop.get("x-default").and_then(Value::as_str) {
                format!("*{d}*")
            } else {
                String::new()
            };
            let text = |k: &str| key.prop.get(k).and_then(Value::as_str);
            let _ = writeln!(
                self.out,
                "| `{}` | {} | {} | {} | {} | {} | {} |",
                key.name,
                cell(&ty),
                cell(&default),
                cell(&self.allowed(key.prop)),
                cell(text("x-unit").unwrap_or_default()),
                cell(
                    &text("x-symbol")
                        .map(|s| format!("`{s}`"))
                        .unwrap_or_default()
                ),
                cell(&text("description").map(paragraph).unwrap_or_default()),
            );
        }
        for (key, list) in values {
            let _ = writeln!(self.out, "\nValues of `{key}`:\n");
            for (value, description) in list {
                let _ = writeln!(self.out, "- `\"{value}\"`: {}", paragraph(&description));
            }
        }
        self.rendered.extend(own);
        if path.is_empty() {
            let order = self.order;
            let rank = |p: &Pending<'_>| {
                order
                    .iter()
                    .position(|o| *o == p.path)
                    .unwrap_or(order.len())
            };
            pending.sort_by_key(rank);
        }
        // The top level's tables are its siblings; deeper ones nest (at most six levels).
        let sub = if path.is_empty() {
            level
        } else {
            (level + 1).min(6)
        };
        for p in pending {
            self.object(&p.heading, &p.path, p.array, p.schema, sub);
        }
    }

    /// The type of a property as written in TOML.
    fn type_name(&self, prop: &'a Value) -> String {
        let (def, _) = self.resolve(prop);
        if prop.as_bool() == Some(true) || def.as_object().is_some_and(Map::is_empty) {
            return "any".into();
        }
        if enum_values(def).is_some() {
            return "string".into();
        }
        match def.get("type").and_then(Value::as_str) {
            Some("integer") => "integer".into(),
            Some("number") => "float".into(),
            Some("string") => "string".into(),
            Some("boolean") => "boolean".into(),
            Some("object") if def.get("properties").is_none() => {
                "table of `\"dotted.path\" = value`".into()
            }
            Some("array") => {
                let inner = self.type_name(&def["items"]);
                let fixed = def
                    .get("minItems")
                    .filter(|m| Some(*m) == def.get("maxItems"));
                match fixed.and_then(Value::as_u64) {
                    Some(n) => format!("[{}]", vec![inner; n as usize].join(", ")),
                    None => format!("array of {}", plural(&inner)),
                }
            }
            _ => "table".into(),
        }
    }

    /// What the schema checks of a property: values, ranges, lengths, patterns.
    fn allowed(&self, prop: &'a Value) -> String {
        let (def, _) = self.resolve(prop);
        let mut parts = Vec::new();
        if let Some(list) = enum_values(def) {
            let names: Vec<String> = list.iter().map(|(v, _)| format!("`\"{v}\"`")).collect();
            parts.push(names.join(", "));
        }
        parts.extend(bounds(prop));
        if prop.get("items").is_some_and(Value::is_object) {
            let (items, _) = self.resolve(&prop["items"]);
            let inner = bounds(items);
            if !inner.is_empty() {
                parts.push(format!("each {}", inner.join(", ")));
            }
            if items.get("items").is_some_and(Value::is_object) {
                let inner = bounds(&items["items"]);
                if !inner.is_empty() {
                    parts.push(format!("each entry {}", inner.join(", ")));
                }
            }
        }
        parts.join("; ")
    }
}

/// Ranges, lengths and patterns of a schema (not of its items).
pub(super) fn bounds(s: &Value) -> Vec<String> {
    let mut out = Vec::new();
    // Integers are non-negative unless a schema says otherwise: `≥ 0` goes without saying.
    let integer = s.get("type").and_then(Value::as_str) == Some("integer");
    let num = |k: &str| {
        s.get(k)
            .and_then(Value::as_f64)
            .filter(|v| !(integer && k == "minimum" && *v == 0.0))
            .map(number)
    };
    let numeric: Vec<String> = [
        (num("minimum"), "≥"),
        (num("exclusiveMinimum"), ">"),
        (num("maximum"), "≤"),
        (num("exclusiveMaximum"), "<"),
    ]
    .into_iter()
    .filter_map(|(v, op)| v.map(|v| format!("{op} {v}")))
    .collect();
    if !numeric.is_empty() {
        out.push(numeric.join(", "));
    }
    if let Some(c) = s.get("not").and_then(|n| n.get("const")) {
        out.push(format!("≠ {c}"));
    }
    let is_array = s.get("type").and_then(Value::as_str) == Some("array");
    let fixed = s.get("minItems").is_some() && s.get("minItems") == s.get("maxItems");
    if is_array && !fixed {
        match (
            s.get("minItems").and_then(Value::as_u64),
            s.get("maxItems").and_then(Value::as_u64),
        ) {
            (Some(a), Some(b)) => out.push(format!("{a} to {} entries", number(b as f64))),
            (Some(a), None) => out.push(format!("at least {a} {}", entries(a))),
            (None, Some(b)) => out.push(format!("at most {} entries", number(b as f64))),
            (None, None) => {}
        }
    }
    if s.get("uniqueItems") == Some(&Value::Bool(true)) {
        out.push("distinct".into());
    }
    match (
        s.get("minLength").and_then(Value::as_u64),
        s.get("maxLength").and_then(Value::as_u64),
    ) {
        (Some(a), Some(b)) => out.push(format!("{a} to {b} characters")),
        (Some(a), None) => out.push(format!("at least {a} {}", characters(a))),
        (None, Some(b)) => out.push(format!("at most {b} characters")),
        (None, None) => {}
    }
    if let Some(p) = s.get("pattern").and_then(Value::as_str) {
        out.push(format!("matches `{p}`"));
    }
    out
}

pub(super) fn entries(n: u64) -> &'static str {
    if n == 1 { "entry" } else { "entries" }
}

pub(super) fn characters(n: u64) -> &'static str {
    if n == 1 { "character" } else { "characters" }
}

/// `integer` → `integers`, `[float, float]` → `[float, float] arrays`.
pub(super) fn plural(t: &str) -> String {
    if t.starts_with('[') {
        format!("{t} pairs")
    } else if let Some(rest) = t.strip_prefix("array of ") {
        format!("arrays of {rest}")
    } else if t == "any" {
        "any values".into()
    } else {
        format!("{t}s")
    }
}

/// A number as written in TOML: integers plain, large ones with digit groups.
pub(super) fn number(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e15 {
        let digits = format!("{}", v.abs() as u64);
        let grouped = if digits.len() > 4 {
            let mut g = String::new();
            for (i, c) in digits.chars().enumerate() {
                if i > 0 && (digits.len() - i) % 3 == 0 {
                    g.push('_');
                }
                g.push(c);
            }
            g
        } else {
            digits
        };
        if v < 0.0 {
            format!("-{grouped}")
        } else {
            grouped
        }
    } else {
        format!("{v:?}")
    }
}

/// A default value as TOML.
pub(super) fn default_text(v: &Value) -> String {
    match v {
        Value::Object(o) if o.is_empty() => "`{}`".into(),
        Value::Object(_) => "*the defaults of its keys*".into(),
        v => format!("`{}`", toml_value(v)),
    }
}

pub(super) fn toml_value(v: &Value) -> String {
    match v {
        Value::Null => String::new(),
        Value::Bool(b) => b.to_string(),
        Value::Number(n) => match (n.as_u64(), n.as_i64(), n.as_f64()) {
            (Some(u), _, _) if !n.is_f64() => u.to_string(),
            (_, Some(i), _) if !n.is_f64() => i.to_string(),
            (_, _, Some(f)) if f != 0.0 && !(1e-3..1e5).contains(&f.abs()) => format!("{f:e}"),
            (_, _, Some(f)) => format!("{f:?}"),
            _ => n.to_string(),
        },
        Value::String(s) => format!("{s:?}"),
        Value::Array(a) => format!(
            "[{}]",
            a.iter().map(toml_value).collect::<Vec<_>>().join(", ")
        ),
        Value::Object(o) => format!(
            "{{ {} }}",
            o.iter()
                .map(|(k, v)| format!("{k} = {}", toml_value(v)))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// The values of a string enum (`oneOf` of `const`s, or `enum`) with their descriptions.
pub(super) fn enum_values(s: &Value) -> Option<Vec<(String, String)>> {
    if let Some(list) = s.get("enum").and_then(Value::as_array) {
        return list
            .iter()
            .map(|v| v.as_str().map(|v| (v.to_string(), String::new())))
            .collect();
    }
    let list = s.get("oneOf")?.as_array()?;
    list.iter()
        .map(|v| {
            let value = v.get("const")?.as_str()?.to_string();
            let description = v
                .get("description")
                .and_then(Value::as_str)
                .unwrap_or_default()
                .to_string();
            Some((value, description))
        })
        .collect()
}

/// The variants of a table tagged by `kind` (a `oneOf` of objects with a constant `kind`).
pub(super) fn tagged_variants(s: &Value) -> Option<&Vec<Value>> {
    let list = s.get("oneOf")?.as_array()?;
    list.iter()
        .all(|v| v.pointer("/properties/kind/const").is_some())
        .then_some(list)
}

pub(super) fn kind_of(variant: &Value) -> &str {
    variant
        .pointer("/properties/kind/const")
        .and_then(Value::as_str)
        .unwrap_or_default()
}

/// `[path]` or `[[path]]`.
pub(super) fn table_name(path: &str, array: bool) -> String {
    if array {
        format!("[[{path}]]")
    } else {
        format!("[{path}]")
    }
}

pub(super) fn last_key(path: &str) -> &str {
    path.rsplit('.').next().unwrap_or(path)
}

/// A doc comment as one line of Markdown.
pub(super) fn paragraph(text: &str) -> String {
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// A table's description without the `[table]: ` its heading already says.
pub(super) fn without_table_prefix(text: &str) -> String {
    match text.split_once("`: ") {
        Some((head, rest)) if head.starts_with("`[") && !head[1..].contains('`') => {
            let mut chars = rest.chars();
            chars
                .next()
                .map(|c| c.to_uppercase().chain(chars).collect())
                .unwrap_or_default()
        }
        _ => text.to_string(),
    }
}

/// Rust doc links `[`Path`]` as plain code `Path`.
pub(super) fn unlink(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(at) = rest.find("[`") {
        let after = &rest[at + 1..];
        match after.find("`]") {
            Some(end)
                if !after[..end + 1].contains('[')
                    && !matches!(after[end + 2..].chars().next(), Some('(' | '[')) =>
            {
                out.push_str(&rest[..at]);
                // Paths of this crate as its users write them.
                let code = &after[..end + 1];
                match code.strip_prefix("`crate::") {
                    Some(tail) => out.push_str(&format!("`sosh_config::{tail}")),
                    None => out.push_str(code),
                }
                rest = &after[end + 2..];
            }
            _ => {
                out.push_str(&rest[..at + 2]);
                rest = &rest[at + 2..];
            }
        }
    }
    out.push_str(rest);
    out
}

/// Text fit for a table cell.
pub(super) fn cell(text: &str) -> String {
    text.replace('|', "\\|")
}

/// The anchor GitHub gives a heading: lower case, punctuation dropped, spaces as `-`.
pub(super) fn slug(heading: &str) -> String {
    heading
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}
