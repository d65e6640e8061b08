//! A seeded fuzz of `shard.json` and of thresholds files: `merge` and the calibration step,
//! in-process, merge or load or fail with a usage or config error, never a panic.

use sosh_sim::Validate;
use std::fs;
use std::panic::AssertUnwindSafe;
use std::path::PathBuf;

use crate::common::*;

/// SplitMix64: a small seeded generator, enough to pick mutations reproducibly.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// A replacement value for a JSON leaf: edge numbers, non-numbers and wrong types.
fn json_junk(rng: &mut Rng, old: &serde_json::Value) -> Option<serde_json::Value> {
    use serde_json::json;
    if let Some(text) = old.as_str().filter(|t| t.contains(" = "))
        && rng.below(2) == 0
    {
        return Some(json!(toml_text_junk(rng, text)));
    }
    let near = old
        .as_u64()
        .map(|x| [x.wrapping_add(1), x.saturating_sub(1)]);
    Some(match rng.below(16) {
        0 => json!(0),
        1 => json!(-1),
        2 => json!(u64::MAX),
        3 => serde_json::from_str("18446744073709551616").unwrap(),
        4 => json!(1e300),
        5 => json!("NaN"),
        6 => json!("inf"),
        7 => serde_json::Value::Null,
        8 => json!(true),
        9 => json!([]),
        10 => json!({}),
        11 => json!("x"),
        12 => json!(0.5),
        13 => return None,
        _ => json!(near.map_or(1, |n| n[rng.below(2)])),
    })
}

/// A TOML text (a shard's sweep or base) with the value of one `key = value` line replaced.
fn toml_text_junk(rng: &mut Rng, text: &str) -> String {
    const VALUES: [&str; 10] = [
        "0",
        "-1",
        "1",
        "18446744073709551615",
        "4294967296",
        "1e308",
        "nan",
        "inf",
        "\"x\"",
        "[]",
    ];
    let lines: Vec<&str> = text.lines().collect();
    let candidates: Vec<usize> = (0..lines.len())
        .filter(|&i| lines[i].contains(" = "))
        .collect();
    let i = candidates[rng.below(candidates.len())];
    let key = lines[i].split(" = ").next().unwrap_or_default();
    let value = VALUES[rng.below(VALUES.len())];
    let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    out[i] = format!("{key} = {value}");
    out.join("\n") + "\n"
}

/// Applies one random change to the JSON value `v`: a leaf replaced or deleted, an array
/// shortened or grown.
fn mutate_json(rng: &mut Rng, v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Object(map) if !map.is_empty() => {
            let keys: Vec<String> = map.keys().cloned().collect();
            let k = &keys[rng.below(keys.len())];
            if rng.below(3) == 0 || !matches!(map[k], serde_json::Value::Array(_)) {
                match json_junk(rng, &map[k]) {
                    Some(x) => {
                        map.insert(k.clone(), x);
                    }
                    None => {
                        map.remove(k);
                    }
                }
            } else {
                mutate_json(rng, map.get_mut(k).unwrap());
            }
        }
        serde_json::Value::Array(items) if !items.is_empty() => match rng.below(4) {
            0 => {
                items.pop();
            }
            1 => {
                let x = items[rng.below(items.len())].clone();
                items.push(x);
            }
            _ => {
                let i = rng.below(items.len());
                if items[i].is_array() && rng.below(2) == 0 {
                    mutate_json(rng, &mut items[i]);
                } else if let Some(x) = json_junk(rng, &items[i]) {
                    items[i] = x;
                } else {
                    items.remove(i);
                }
            }
        },
        other => {
            if let Some(x) = json_junk(rng, other) {
                *other = x;
            }
        }
    }
}

/// Runs a `sosh` command line in this process; `Err` if it panicked.
fn in_process(args: &[&str]) -> std::thread::Result<anyhow::Result<()>> {
    use clap::{Args, FromArgMatches, Subcommand};
    let cmd = sosh_cli::GlobalArgs::augment_args(sosh_cli::Command::augment_subcommands(
        clap::Command::new("sosh"),
    ));
    let matches = cmd.try_get_matches_from(args).expect("arguments parse");
    let command = sosh_cli::Command::from_arg_matches(&matches).expect("a command");
    // `--quiet` and the limits, as the command line takes them.
    sosh_cli::GlobalArgs::from_arg_matches(&matches)
        .expect("global flags")
        .install()
        .expect("limits");
    std::panic::catch_unwind(AssertUnwindSafe(|| command.run()))
}

/// Counts of a fuzz run.
#[derive(Debug, Default)]
struct Tally {
    unchanged: usize,
    succeeded: usize,
    refused: usize,
}

#[test]
fn fuzzed_shard_manifests_merge_or_fail_with_a_usage_error() {
    let dir = scratch("fuzz-shards");
    let originals = shards(&dir);
    let texts: Vec<serde_json::Value> = originals
        .iter()
        .map(|d| serde_json::from_str(&fs::read_to_string(d.join("shard.json")).unwrap()).unwrap())
        .collect();
    let work: Vec<PathBuf> = (0..2).map(|i| dir.join(format!("w{i}"))).collect();
    for (o, w) in originals.iter().zip(&work) {
        copy_dir(o, w);
    }
    let mut rng = Rng(0x5eed_0001);
    let mut tally = Tally::default();
    for case in 0..2000 {
        let mut mutated = texts.clone();
        // One to three changes, to one shard or (as a consistent tampering) to both.
        let both = rng.below(4) == 0;
        let target = rng.below(2);
        for _ in 0..1 + rng.below(3) {
            if both {
                // The same change to both: one seed for the two.
                let seed = rng.next();
                for m in &mut mutated {
                    mutate_json(&mut Rng(seed), m);
                }
            } else {
                mutate_json(&mut rng, &mut mutated[target]);
            }
        }
        if mutated == texts {
            tally.unchanged += 1;
            continue;
        }
        for (m, w) in mutated.iter().zip(&work) {
            let mut text = serde_json::to_string_pretty(m).unwrap();
            if rng.below(20) == 0 {
                // Cut short at a character boundary.
                let mut at = rng.below(text.len());
                while !text.is_char_boundary(at) {
                    at -= 1;
                }
                text.truncate(at);
            }
            fs::write(w.join("shard.json"), text).unwrap();
        }
        let out = dir.join(format!("m{case}"));
        let mut args = vec!["sosh", "merge", "--quiet", "--out", s(&out)];
        let order = if rng.below(2) == 0 { [0, 1] } else { [1, 0] };
        args.extend(order.map(|i| s(&work[i])));
        match in_process(&args) {
            Err(_) => panic!("case {case} panicked: {mutated:?}"),
            Ok(Ok(())) => {
                tally.succeeded += 1;
                fs::remove_dir_all(&out).ok();
            }
            Ok(Err(e)) => {
                let line = sosh_cli::error_line(&e);
                assert!(
                    sosh_cli::is_usage_error(&e),
                    "case {case}: not a usage error: {line}"
                );
                assert!(!line.contains('\n'), "case {case}: {line}");
                assert!(!out.exists(), "case {case}: {line}");
                tally.refused += 1;
            }
        }
    }
    eprintln!("shard.json fuzz: {tally:?}");
    assert!(tally.refused > 1000, "{tally:?}");
    fs::remove_dir_all(&dir).ok();
}

/// A replacement for a TOML leaf.
fn toml_junk(rng: &mut Rng, old: &toml::Value) -> Option<toml::Value> {
    use toml::Value as V;
    Some(match rng.below(14) {
        0 => V::Integer(0),
        1 => V::Integer(-1),
        2 => V::Integer(i64::MAX),
        3 => V::Float(f64::NAN),
        4 => V::Float(f64::INFINITY),
        5 => V::Float(f64::NEG_INFINITY),
        6 => V::Float(1e308),
        7 => V::Float(-0.5),
        8 => V::String("nan".into()),
        9 => V::Boolean(true),
        10 => V::Array(Vec::new()),
        11 => return None,
        12 => match old {
            V::Integer(i) => V::Integer(i.saturating_add(1)),
            V::Float(f) => V::Float(f * 2.0),
            other => other.clone(),
        },
        _ => V::Float(0.0),
    })
}

fn mutate_toml(rng: &mut Rng, v: &mut toml::Value) {
    match v {
        toml::Value::Table(t) if !t.is_empty() => {
            let keys: Vec<String> = t.keys().cloned().collect();
            let k = &keys[rng.below(keys.len())];
            let nested = matches!(t[k], toml::Value::Array(_) | toml::Value::Table(_));
            if nested && rng.below(4) != 0 {
                mutate_toml(rng, t.get_mut(k).unwrap());
            } else {
                match toml_junk(rng, &t[k]) {
                    Some(x) => {
                        t.insert(k.clone(), x);
                    }
                    None => {
                        t.remove(k);
                    }
                }
            }
        }
        toml::Value::Array(items) if !items.is_empty() => match rng.below(5) {
            0 => {
                items.remove(rng.below(items.len()));
            }
            1 => {
                let x = items[rng.below(items.len())].clone();
                items.push(x);
            }
            2 => {
                let (i, j) = (rng.below(items.len()), rng.below(items.len()));
                items.swap(i, j);
            }
            _ => {
                let i = rng.below(items.len());
                mutate_toml(rng, &mut items[i]);
            }
        },
        other => {
            if let Some(x) = toml_junk(rng, other) {
                *other = x;
            }
        }
    }
}

#[test]
fn fuzzed_thresholds_files_load_or_fail_with_a_config_error() {
    let dir = scratch("fuzz-thresholds");
    let (cfg, text) = calibrated(&dir);
    let th = dir.join("th.toml");
    let original: toml::Value = toml::from_str(&text).unwrap();
    let config = sosh_sim::ExperimentConfig::load(&cfg).unwrap();
    let mut rng = Rng(0x5eed_0002);
    let mut tally = Tally::default();
    for case in 0..2000 {
        let mut v = original.clone();
        for _ in 0..1 + rng.below(3) {
            mutate_toml(&mut rng, &mut v);
        }
        if v == original {
            tally.unchanged += 1;
            continue;
        }
        let mut text = match toml::to_string(&v) {
            Ok(t) => t,
            // Some shapes have no TOML text (a table after a value in an array).
            Err(_) => {
                tally.unchanged += 1;
                continue;
            }
        };
        if rng.below(20) == 0 {
            let mut at = rng.below(text.len());
            while !text.is_char_boundary(at) {
                at -= 1;
            }
            text.truncate(at);
        }
        fs::write(&th, &text).unwrap();
        let config = config.clone();
        let r = std::panic::catch_unwind(AssertUnwindSafe(|| {
            config.validate().and_then(sosh_sim::Experiment::calibrate)
        }));
        match r {
            Err(_) => panic!("case {case} panicked:\n{text}"),
            Ok(Ok(exp)) => {
                let th = exp
                    .detection
                    .as_ref()
                    .and_then(|d| d.setup.thresholds.clone())
                    .expect("thresholds");
                assert!(
                    th.links
                        .iter()
                        .map(|l| l.stats)
                        .chain(th.agents.iter().copied())
                        .all(|s| s.mean.is_finite() && s.std.is_finite() && s.std >= 0.0),
                    "case {case}:\n{text}"
                );
                tally.succeeded += 1;
            }
            Ok(Err(e)) => {
                assert!(!e.to_string().contains('\n'), "case {case}: {e}");
                tally.refused += 1;
            }
        }
    }
    eprintln!("thresholds fuzz: {tally:?}");
    assert!(tally.refused > 1000, "{tally:?}");
    fs::remove_dir_all(&dir).ok();
}
