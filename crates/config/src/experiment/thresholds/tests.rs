//! Unit tests of the thresholds file: what it reads, and errors naming the file and field.

use super::*;

const FILE: &str = r#"experiment = "t"
predictor = "nominal"
warm_up = 2
trials = 4
kappa = 3.0
floor = 1e-9

[[link]]
agent = 0
neighbor = 1
count = 10
mean = 0.5
std = 0.1
delta = 0.8

[[link]]
agent = 1
neighbor = 0
count = 10
mean = 0.5
std = 0.1
delta = 0.8

[[agent]]
agent = 1
count = 10
mean = 0.5
std = 0.1
delta = 0.8

[[agent]]
agent = 0
count = 10
mean = 0.5
std = 0.1
delta = 0.8
"#;

fn load_text(tag: &str, text: &str) -> Result<ThresholdsFile, ConfigError> {
    let dir = std::env::temp_dir().join(format!("sosh-th-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("th.toml");
    std::fs::write(&path, text).unwrap();
    let r = ThresholdsFile::load(&path);
    std::fs::remove_dir_all(&dir).ok();
    r
}

/// Replaces the `n`th occurrence (from 0) of `from` in `text`.
fn nth(text: &str, from: &str, to: &str, n: usize) -> String {
    let (i, _) = text.match_indices(from).nth(n).unwrap();
    format!("{}{to}{}", &text[..i], &text[i + from.len()..])
}

/// The range spans the links' deltas, not the agents'.
#[test]
fn link_delta_range_spans_the_links() {
    let text = nth(FILE, "delta = 0.8", "delta = 0.7", 0);
    let text = nth(&text, "delta = 0.8", "delta = 5.0", 2);
    let file = load_text("range", &text).unwrap();
    assert_eq!(file.link_delta_range(), (0.7, 0.8));
    let mut none = file.clone();
    none.link.clear();
    assert_eq!(none.link_delta_range(), (f64::INFINITY, f64::NEG_INFINITY));
}

#[test]
fn thresholds_file_values_are_checked_naming_the_file_and_field() {
    let ok = load_text("ok", FILE).unwrap();
    assert_eq!(ok.into_thresholds().agents.len(), 2);
    for (text, field, says) in [
        (nth(FILE, "mean = 0.5", "mean = nan", 1), "link[1].mean", "NaN"),
        (nth(FILE, "std = 0.1", "std = -1.0", 0), "link[0].std", "-1"),
        (FILE.replace("floor = 1e-9", "floor = nan"), "floor", "NaN"),
        (FILE.replace("kappa = 3.0", "kappa = inf"), "kappa", "inf"),
        (nth(FILE, "delta = 0.8", "delta = -inf", 3), "agent[1].delta", "-inf"),
        (nth(FILE, "mean = 0.5", "mean = inf", 2), "agent[0].mean", "inf"),
        (nth(FILE, "agent = 1\ncount", "agent = 0\ncount", 0), "agent[1].agent", "two rows"),
        (nth(FILE, "agent = 1\ncount", "agent = 7\ncount", 0), "agent[0].agent", "got 7"),
        (nth(FILE, "count = 10", "count = -1", 0), "link[0].count", "invalid value"),
        (nth(FILE, "mean = 0.5", "mean = \"x\"", 0), "link[0].mean", "invalid type"),
        (
            FILE.replace("floor = 1e-9\n", "floor = 1e-9\n[in_sample]\nper_link_step = 2.0\nper_agent_step = 0.0\nagent_sum_per_agent_step = 0.0\nlink_steps = 1\nagent_steps = 1\n"),
            "in_sample.per_link_step",
            "[0, 1]",
        ),
    ] {
        let e = load_text("bad", &text).unwrap_err();
        assert!(
            e.key.ends_with(&format!("th.toml: {field}")) && e.to_string().contains(says),
            "{field}: {e}"
        );
        assert!(!e.to_string().contains('\n'), "{e}");
    }
    let e = load_text("syntax", &FILE.replace("kappa = 3.0", "kappa = ")).unwrap_err();
    assert!(e.key.ends_with("th.toml"), "{e}");
    assert!(e.message().starts_with("line 5, column "), "{e}");
    let e = ThresholdsFile::load(Path::new("/nonexistent/th.toml")).unwrap_err();
    assert_eq!(e.key, "detection.thresholds", "{e}");
}
