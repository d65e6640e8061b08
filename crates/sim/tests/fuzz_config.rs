//! Fuzzing the config loader and validation (no simulation): 10^4 mutants of the shipped
//! configs, none of which may panic; each either loads or fails with a one-line error that
//! names a key.

use std::panic::{AssertUnwindSafe, catch_unwind};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sosh_sim::ExperimentConfig;
use sosh_sim::config::Limits;

const VALUES: &[&str] = &[
    "0",
    "1",
    "-1",
    "2",
    "3",
    "1e308",
    "-1e308",
    "1e-320",
    "nan",
    "inf",
    "-inf",
    "18446744073709551615",
    "9223372036854775807",
    "4611686018427387904",
    "1099511627776",
    "1000000",
    "0.5",
    "\"\"",
    "\"../x\"",
    "\"none\"",
    "\"ring\"",
    "\"gaussian\"",
    "\"taylor2\"",
    "\"oracle\"",
    "[]",
    "[2, 2]",
    "[0, 1]",
    "[1e308, 1e308]",
    "[[0, 1], [1, 2]]",
    "{}",
    "{ kind = \"gaussian\" }",
    "{ scale = 1.0 }",
    "true",
];

const KEYS: &[&str] = &[
    "name",
    "seed",
    "trials",
    "steps",
    "dt",
    "divergence_bound",
    "kind",
    "n",
    "k",
    "p",
    "rows",
    "cols",
    "radius",
    "edges",
    "agents",
    "vector",
    "scale",
    "start",
    "end",
    "window",
    "v_at",
    "steady_window",
    "auc_end",
    "bootstrap",
    "min_survivors",
    "f",
    "variant",
    "c",
    "gamma",
    "m",
    "hallucination",
    "horizon",
    "calibration_trials",
    "warm_up",
    "kappa",
    "dim",
    "positions",
    "spacing",
    "bogus_key",
];

const HEADERS: &[&str] = &[
    "[graph]",
    "[attack]",
    "[metrics]",
    "[[method]]",
    "[noise]",
    "[detection]",
    "[[detection.scenario]]",
    "[attack.random]",
];

fn pick<'a>(rng: &mut ChaCha8Rng, from: &[&'a str]) -> &'a str {
    from[rng.random_range(0..from.len())]
}

fn mutate(doc: &str, rng: &mut ChaCha8Rng) -> String {
    let mut lines: Vec<String> = doc.lines().map(str::to_string).collect();
    for _ in 0..rng.random_range(1..=4) {
        if lines.is_empty() {
            lines.push(String::new());
        }
        let i = rng.random_range(0..lines.len());
        match rng.random_range(0..9) {
            // Replace a value.
            0..=3 => {
                if let Some((k, _)) = lines[i].split_once('=') {
                    let v = if rng.random_bool(0.2) {
                        rng.random_range(0..5000u64).to_string()
                    } else {
                        pick(rng, VALUES).to_string()
                    };
                    lines[i] = format!("{k}= {v}");
                }
            }
            4 => {
                lines.remove(i);
            }
            5 => {
                let l = lines[i].clone();
                lines.insert(i, l);
            }
            6 => {
                let l = format!("{} = {}", pick(rng, KEYS), pick(rng, VALUES));
                lines.insert(i, l);
            }
            7 => lines.insert(i, pick(rng, HEADERS).to_string()),
            _ => {
                // Damage one character.
                let chars: Vec<char> = lines[i].chars().collect();
                if !chars.is_empty() {
                    let at = rng.random_range(0..chars.len());
                    let with = pick(rng, &["[", "]", "{", "}", "=", "\"", ",", ".", "#", "'"]);
                    lines[i] = chars[..at].iter().collect::<String>()
                        + with
                        + &chars[at + 1..].iter().collect::<String>();
                }
            }
        }
    }
    lines.join("\n")
}

#[test]
fn ten_thousand_mutants_never_panic() {
    // Small limits keep every accepted mutant cheap to build.
    Limits::set_current(Limits {
        memory_bytes: 2e8,
        work: 1e9,
    });
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs");
    let seeds: Vec<String> = ["paper.toml", "detect.toml", "gamma_sweep.toml"]
        .iter()
        .map(|f| std::fs::read_to_string(format!("{root}/{f}")).unwrap())
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (mut accepted, mut rejected) = (0, 0);
    for round in 0..10_000 {
        let base = &seeds[round % seeds.len()];
        let doc = mutate(base, &mut rng);
        let result = catch_unwind(AssertUnwindSafe(|| {
            ExperimentConfig::from_toml_str(&doc).and_then(|c| c.check())
        }));
        match result {
            Ok(Ok(_)) => accepted += 1,
            Ok(Err(e)) => {
                let msg = e.to_string();
                assert!(!msg.contains('\n'), "multi-line error {msg:?} for\n{doc}");
                assert!(!e.key.is_empty(), "error without a key: {msg}");
                rejected += 1;
            }
            Err(_) => panic!("round {round}: the loader panicked on\n{doc}"),
        }
    }
    // The mutants exercise both paths.
    assert!(
        accepted > 100 && rejected > 1000,
        "{accepted} accepted, {rejected} rejected"
    );
}
