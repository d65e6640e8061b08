//! The config reference and the JSON Schemas: the committed `docs/config.md` and
//! `docs/schema/*.schema.json` are what `sosh_config::reference` generates (with
//! `SOSH_REFRESH_DOCS=1` this test rewrites them), the schemas are valid draft-7 schemas,
//! `.taplo.toml` associates every file of `configs/` with its schema, and every shipped file
//! validates against it (checked with the `jsonschema` crate, the TOML converted to JSON).
//! The schemas also refuse what the config loader refuses on its own, and accept what it
//! accepts.

use sosh_sim::Validate;
use std::path::{Path, PathBuf};

use serde_json::Value;
use sosh_config::reference::{
    REFRESH_COMMAND, config_schema, generated_files, sweep_schema, thresholds_schema,
};
use sosh_config::sweep::SweepFile;
use sosh_sim::ExperimentConfig;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn generated_files_are_up_to_date() {
    let refresh = std::env::var_os("SOSH_REFRESH_DOCS").is_some_and(|v| v == "1");
    let mut stale = Vec::new();
    for (path, text) in generated_files() {
        let file = workspace().join(path);
        if refresh {
            std::fs::create_dir_all(file.parent().unwrap()).unwrap();
            std::fs::write(&file, &text).unwrap();
        } else if std::fs::read_to_string(&file).ok().as_deref() != Some(text.as_str()) {
            stale.push(path);
        }
    }
    assert!(
        stale.is_empty(),
        "{} out of date with the serde types of sosh-config: run `{REFRESH_COMMAND}` and commit the result",
        stale.join(", ")
    );
}

fn validator(schema: &Value) -> jsonschema::Validator {
    assert!(
        jsonschema::draft7::meta::is_valid(schema),
        "not a draft-7 schema"
    );
    jsonschema::draft7::new(schema).expect("the schema compiles")
}

#[test]
fn schemas_are_draft7_and_describe_every_key() {
    for schema in [config_schema(), sweep_schema(), thresholds_schema()] {
        validator(&schema);
        assert_eq!(schema["$schema"], "http://json-schema.org/draft-07/schema#");
        // Every property of every table has a description (a doc comment on its field).
        let mut tables = vec![&schema];
        tables.extend(schema["definitions"].as_object().unwrap().values());
        let mut objects = Vec::new();
        for t in tables {
            objects.push(t);
            if let Some(variants) = t.get("oneOf").and_then(Value::as_array) {
                objects.extend(variants);
            }
        }
        for o in objects {
            for (key, prop) in o
                .get("properties")
                .and_then(Value::as_object)
                .into_iter()
                .flatten()
            {
                if key == "kind" && prop.get("const").is_some() {
                    continue;
                }
                assert!(
                    prop.get("description").and_then(Value::as_str).is_some(),
                    "{key} of {} has no description",
                    o["description"]
                );
            }
        }
    }
}

#[test]
fn the_reference_lists_every_key() {
    let md = sosh_config::reference::config_markdown();
    for schema in [config_schema(), sweep_schema(), thresholds_schema()] {
        let text = schema.to_string();
        let props: Vec<String> = collect_keys(&schema);
        for key in props {
            assert!(
                md.contains(&format!("| `{key}` |")),
                "key {key} of {} is missing from docs/config.md",
                &text[..60]
            );
        }
    }
    // Every link to a section of the page lands on a heading, and no two headings share an
    // anchor (GitHub's: lower case, punctuation dropped, spaces as dashes).
    let slug = |h: &str| -> String {
        h.to_lowercase()
            .chars()
            .filter_map(|c| match c {
                ' ' => Some('-'),
                c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
                _ => None,
            })
            .collect()
    };
    let mut anchors = std::collections::BTreeSet::new();
    for line in md.lines().filter(|l| l.starts_with('#')) {
        let anchor = slug(line.trim_start_matches('#').trim());
        assert!(
            anchors.insert(anchor.clone()),
            "two headings give #{anchor}"
        );
    }
    for link in md.split("](#").skip(1) {
        let anchor = &link[..link.find(')').unwrap()];
        assert!(anchors.contains(anchor), "no heading for #{anchor}");
    }
    // The paper's symbols and the units are there.
    for needle in ["| `Δt` |", "| `γ` |", "| `κ` |", "| `F` |", "time per step"] {
        assert!(md.contains(needle), "{needle}");
    }
}

fn collect_keys(v: &Value) -> Vec<String> {
    let mut out = Vec::new();
    match v {
        Value::Object(o) => {
            if let Some(Value::Object(props)) = o.get("properties") {
                out.extend(props.keys().filter(|k| *k != "kind").cloned());
            }
            for (k, sub) in o {
                if k != "default" && k != "const" && k != "enum" {
                    out.extend(collect_keys(sub));
                }
            }
        }
        Value::Array(a) => a.iter().for_each(|x| out.extend(collect_keys(x))),
        _ => {}
    }
    out
}

/// A glob of `.taplo.toml`: `*` matches any run of characters but `/`.
fn glob(pattern: &str, path: &str) -> bool {
    match pattern.split_once('*') {
        None => pattern == path,
        Some((head, tail)) => {
            let Some(rest) = path.strip_prefix(head) else {
                return false;
            };
            (0..=rest.len())
                .take_while(|&i| !rest[..i].contains('/'))
                .filter(|&i| rest.is_char_boundary(i))
                .any(|i| glob(tail, &rest[i..]))
        }
    }
}

fn strings(v: Option<&toml::Value>) -> Vec<String> {
    v.and_then(toml::Value::as_array)
        .map(|a| {
            a.iter()
                .filter_map(|s| s.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default()
}

/// The schema `.taplo.toml` associates with `path` (relative to the workspace), if any.
fn schema_of(taplo: &toml::Table, path: &str) -> Option<String> {
    let rules = taplo.get("rule").and_then(toml::Value::as_array).unwrap();
    let matching: Vec<String> = rules
        .iter()
        .filter(|r| {
            strings(r.get("include")).iter().any(|p| glob(p, path))
                && !strings(r.get("exclude")).iter().any(|p| glob(p, path))
        })
        .filter_map(|r| r.get("schema")?.get("path")?.as_str().map(String::from))
        .collect();
    assert!(matching.len() <= 1, "{path}: several schemas {matching:?}");
    matching.into_iter().next()
}

fn to_json(text: &str) -> Value {
    let table: toml::Table = toml::from_str(text).unwrap();
    serde_json::to_value(table).unwrap()
}

fn errors(schema: &Value, instance: &Value) -> Vec<String> {
    validator(schema)
        .iter_errors(instance)
        .map(|e| format!("{}: {e}", e.instance_path()))
        .collect()
}

#[test]
fn every_shipped_file_validates_against_the_schema_taplo_gives_it() {
    let root = workspace();
    let taplo: toml::Table =
        toml::from_str(&std::fs::read_to_string(root.join(".taplo.toml")).unwrap()).unwrap();
    let mut names: Vec<String> = std::fs::read_dir(root.join("configs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    names.sort();
    let (mut configs, mut sweeps) = (0, 0);
    for name in names {
        let rel = format!("configs/{name}");
        let text = std::fs::read_to_string(root.join(&rel)).unwrap();
        let Some(schema_path) = schema_of(&taplo, &rel) else {
            // Only the paper's table is not a config.
            assert_eq!(name, "table1.toml", "{rel} has no schema in .taplo.toml");
            continue;
        };
        // The schema as generated: the committed file is that (see above), and a refresh
        // running beside this test may be rewriting it.
        let text_of_schema = generated_files()
            .into_iter()
            .find(|(p, _)| *p == schema_path)
            .unwrap_or_else(|| panic!("{rel}: .taplo.toml names {schema_path}, not generated"))
            .1;
        let schema: Value = serde_json::from_str(&text_of_schema).unwrap();
        let found = errors(&schema, &to_json(&text));
        assert!(found.is_empty(), "{rel} against {schema_path}: {found:#?}");
        // The loader agrees on the kind of file.
        if schema_path.ends_with("sweep.schema.json") {
            SweepFile::parse(&text).unwrap_or_else(|e| panic!("{rel}: {e}"));
            sweeps += 1;
        } else {
            assert!(schema_path.ends_with("config.schema.json"), "{schema_path}");
            ExperimentConfig::from_toml_str(&text).unwrap_or_else(|e| panic!("{rel}: {e}"));
            configs += 1;
        }
    }
    assert!(
        configs >= 3 && sweeps >= 4,
        "{configs} configs, {sweeps} sweeps"
    );
}

const PAPER: &str = r#"
name = "t"
seed = 1
trials = 2
steps = 10
dt = 0.05
[graph]
kind = "complete"
n = 5
[formation]
kind = "polygon"
[initial]
low = -0.5
high = 1.5
[attack]
agents = [2]
kind = "bias"
vector = [3.0, 3.0]
[metrics]
v_at = 5
steady_window = [6, 9]
auc_end = 5
[[method]]
kind = "none"
[[method]]
kind = "wmsr"
f = 1
"#;

/// Configs the loader refuses on their own (whatever the other keys), each with the key the
/// schema names.
#[test]
fn the_schema_refuses_what_the_loader_refuses() {
    let schema = config_schema();
    assert!(errors(&schema, &to_json(PAPER)).is_empty());
    ExperimentConfig::from_toml_str(PAPER)
        .unwrap()
        .validate()
        .unwrap();
    let cases = [
        ("trials = 2", "trials = 2\ntrails = 3"),
        ("trials = 2", "trials = 0"),
        ("dt = 0.05", "dt = 0.0"),
        ("name = \"t\"", "name = \"../t\""),
        ("kind = \"complete\"", "kind = \"ring\""),
        ("n = 5", "n = 5\np = 0.5"),
        ("kind = \"bias\"\nvector = [3.0, 3.0]", "kind = \"bias\""),
        ("kind = \"bias\"", "kind = \"noise\""),
        ("agents = [2]", "agents = [2, 2]"),
        ("low = -0.5\n", ""),
        ("f = 1", "f = 0"),
        ("f = 1", "f = 1\nvariant = \"odd\""),
        ("kind = \"none\"", "kind = \"none\"\nf = 1"),
        ("auc_end = 5", "auc_end = 5\nsettle_fraction = 1.0"),
        ("auc_end = 5", "auc_end = 5\nbootstrap = 1"),
        (
            "[[method]]\nkind = \"none\"",
            "[[method]]\nkind = \"huber\"\nc = 0.0",
        ),
        (
            "[[method]]\nkind = \"none\"",
            "[[method]]\nkind = \"sosh_oracle\"\ngamma = 0.3",
        ),
        (
            "[[method]]\nkind = \"none\"",
            "[noise]\nprocess = { kind = \"gaussian\", scale = -1.0 }\n[[method]]\nkind = \"none\"",
        ),
    ];
    for (from, to) in cases {
        assert!(PAPER.contains(from), "{from}");
        let text = PAPER.replacen(from, to, 1);
        let loader = ExperimentConfig::from_toml_str(&text).and_then(|c| c.validate());
        assert!(loader.is_err(), "the loader accepts {to:?}");
        let found = errors(&schema, &to_json(&text));
        assert!(!found.is_empty(), "the schema accepts {to:?}");
    }
}

#[test]
fn the_sweep_schema_refuses_what_the_sweep_parser_refuses() {
    let schema = sweep_schema();
    let ok = "base = \"b.toml\"\n[[axis]]\npath = \"dt\"\nvalues = [0.1]\n";
    assert!(errors(&schema, &to_json(ok)).is_empty());
    SweepFile::parse(ok).unwrap();
    let theory = format!("{ok}[theory]\nalpha = 2.0\n");
    assert!(
        errors(&schema, &to_json(&theory)).is_empty(),
        "γ and M from the base"
    );
    for (from, to) in [
        ("base = \"b.toml\"\n", ""),
        ("path = \"dt\"", "path = \"dt\"\nbogus = 1"),
        ("path = \"dt\"", "paths = []"),
        (
            "values = [0.1]",
            "values = [0.1]\nrange = { start = 0.0, stop = 1.0, num = 3 }",
        ),
        ("values = [0.1]", "range = { start = 0.0, stop = 1.0 }"),
        (
            "values = [0.1]",
            "logspace = { start = 0.0, stop = 1.0, num = 3 }",
        ),
        ("base = \"b.toml\"", "base = \"b.toml\"\nname = \".hidden\""),
    ] {
        let text = ok.replacen(from, to, 1);
        let parsed = SweepFile::parse(&text).and_then(|f| sosh_config::sweep::expand_axes(f.axis));
        assert!(parsed.is_err(), "the parser accepts {to:?}");
        assert!(
            !errors(&schema, &to_json(&text)).is_empty(),
            "the schema accepts {to:?}"
        );
    }
}

#[test]
fn a_written_thresholds_file_validates() {
    let exp = ExperimentConfig::from_toml_str(PAPER)
        .unwrap()
        .validate()
        .unwrap();
    let predictor = sosh_detect::Predictor::Nominal;
    let cal = sosh_sim::calibrate(&exp, &predictor, 1, 2);
    let file = sosh_sim::ThresholdsFile::new("t", &cal, 2, 3.0, 1e-9);
    let found = errors(&thresholds_schema(), &to_json(&file.to_toml()));
    assert!(found.is_empty(), "{found:#?}");
}
