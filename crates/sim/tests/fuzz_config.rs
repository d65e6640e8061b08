//! Fuzzing the config loader, validation and the sweep-file parser (no simulation): mutants
//! of the shipped configs and sweep files, generated huge lists, huge integers under raised
//! limits, long keys and values with control characters. None may panic; each either loads
//! with finite estimates or fails with a one-line error of bounded length that names a key.

use sosh_sim::{Resources, Validate};
use std::panic::{AssertUnwindSafe, catch_unwind};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sosh_config::sweep::{Plan, SweepFile, expand_axes, product};
use sosh_sim::ExperimentConfig;
use sosh_sim::config::{Limits, MAX_LIST_ENTRIES};

/// Longest error message accepted, in characters.
const MAX_CHARS: usize = 400;

/// Limits far beyond any machine: only what cannot be allocated at all is refused.
const RAISED: Limits = Limits {
    memory_bytes: 1e30,
    work: 1e30,
};

/// Small limits keep every accepted mutant cheap to build (the same in every test).
fn small_limits() {
    Limits::set_current(Limits {
        memory_bytes: 2e8,
        work: 1e9,
    });
}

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
    "140737488355328",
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
    "\"a\\nb\"",
    "\"\\u001b[31mred\"",
    "\"tab\\there\"",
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
    "kappa_sweep",
    "label",
    "states",
    "stride",
    "dim",
    "positions",
    "spacing",
    "bogus_key",
    "\"key\\nwith\\u001bcontrols\"",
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
    "[trajectories]",
    "[initial]",
    "[formation]",
];

/// Values, keys and headers of sweep files.
const SWEEP_VALUES: &[&str] = &[
    "\"graph.n\"",
    "\"trials\"",
    "\"method.0.gamma\"",
    "\"method.99.gamma\"",
    "\"attack.vector.0\"",
    "\"detection.kappa\"",
    "\"a..b\"",
    "\"\"",
    "[\"dt\", \"seed\"]",
    "[1, 2, 3]",
    "[0.1, 1e308, -1e308]",
    "[4611686018427387904]",
    "[\"x\", \"x\"]",
    "[\"a\\nb\", \"c\\u001b\"]",
    "{ start = 0.0, stop = 1.0, num = 3 }",
    "{ start = 0.0, stop = 1.0, num = 100000000 }",
    "{ start = 1, stop = 9223372036854775807, step = 1 }",
    "{ start = -9223372036854775808, stop = 9223372036854775807, step = 4611686018427387904 }",
    "{ start = 9223372036854775807, stop = -9223372036854775808, step = -1 }",
    "{ start = 1e-300, stop = 1e300, num = 4 }",
    "{ start = 0.0, stop = 1.0, step = 1 }",
    "{ kind = \"cycle\", n = 7 }",
    "{ kind = \"circulant\", n = 10, k = 4611686018427387904 }",
    "{ agents = [2], kind = \"bias\", vector = [3.0, 3.0], start = 50 }",
];

const SWEEP_KEYS: &[&str] = &[
    "path",
    "paths",
    "values",
    "range",
    "logspace",
    "labels",
    "base",
    "name",
    "output",
    "\"graph.n\"",
    "\"trials\"",
    "\"metrics.bootstrap\"",
    "gamma",
    "bogus",
];

const SWEEP_HEADERS: &[&str] = &["[[axis]]", "[set]", "[theory]"];

fn pick<'a>(rng: &mut ChaCha8Rng, from: &[&'a str]) -> &'a str {
    from[rng.random_range(0..from.len())]
}

/// What a mutation may write.
struct Vocabulary {
    values: &'static [&'static str],
    keys: &'static [&'static str],
    headers: &'static [&'static str],
}

const CONFIG_WORDS: Vocabulary = Vocabulary {
    values: VALUES,
    keys: KEYS,
    headers: HEADERS,
};

const SWEEP_WORDS: Vocabulary = Vocabulary {
    values: SWEEP_VALUES,
    keys: SWEEP_KEYS,
    headers: SWEEP_HEADERS,
};

fn mutate(doc: &str, words: &Vocabulary, rng: &mut ChaCha8Rng) -> String {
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
                    let v = match rng.random_range(0..10) {
                        0 | 1 => rng.random_range(0..5000u64).to_string(),
                        2 => pick(rng, VALUES).to_string(),
                        _ => pick(rng, words.values).to_string(),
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
                let l = format!("{} = {}", pick(rng, words.keys), pick(rng, words.values));
                lines.insert(i, l);
            }
            7 => lines.insert(i, pick(rng, words.headers).to_string()),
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

fn read(file: &str) -> String {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs");
    std::fs::read_to_string(format!("{root}/{file}")).unwrap()
}

/// The shipped experiment configs.
fn configs() -> Vec<String> {
    ["paper.toml", "detect.toml", "sweep_base.toml"]
        .iter()
        .map(|f| read(f))
        .collect()
}

/// Asserts that an error message is one line of bounded length with a key.
fn assert_message(msg: &str, key: &str, doc: &str) {
    let shown: String = doc.chars().take(2000).collect();
    assert!(
        !msg.contains(['\n', '\r', '\u{1b}', '\u{2028}']),
        "multi-line error {msg:?} for\n{shown}"
    );
    assert!(
        msg.chars().count() <= MAX_CHARS,
        "{} chars: {msg:?} for\n{shown}",
        msg.chars().count()
    );
    assert!(!key.is_empty(), "error without a key: {msg}");
}

/// Outcome counts of a batch of mutants.
#[derive(Debug, Default)]
struct Counts {
    accepted: usize,
    rejected: usize,
}

/// Loads and checks one config text under the small limits, and its estimate and resource
/// check under raised limits: no panic; accepted with finite estimates, or refused with a
/// short one-line message naming a key. Returns whether the small-limit check accepted it.
fn check_config(doc: &str, what: &str) -> bool {
    let result = catch_unwind(AssertUnwindSafe(|| {
        ExperimentConfig::from_toml_str(doc).map(|c| {
            let estimate = c.estimate();
            let raised = c.check_resources(&RAISED);
            (estimate, raised, c.check())
        })
    }));
    let shown: String = doc.chars().take(2000).collect();
    match result {
        Err(_) => panic!("{what}: the loader panicked on\n{shown}"),
        Ok(Err(e)) => {
            assert_message(&e.to_string(), &e.key, doc);
            false
        }
        Ok(Ok((estimate, raised, checked))) => {
            assert!(
                estimate.memory_bytes.is_finite() && estimate.work.is_finite(),
                "{what}: estimate {estimate:?} for\n{shown}"
            );
            if let Err(e) = raised {
                assert_message(&e.to_string(), &e.key, doc);
            }
            match checked {
                Ok(_) => true,
                Err(e) => {
                    assert_message(&e.to_string(), &e.key, doc);
                    false
                }
            }
        }
    }
}

fn tally(counts: &mut Counts, accepted: bool) {
    if accepted {
        counts.accepted += 1;
    } else {
        counts.rejected += 1;
    }
}

#[test]
fn mutants_of_the_shipped_configs_never_panic() {
    small_limits();
    let seeds = configs();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut counts = Counts::default();
    for round in 0..7_000 {
        let doc = mutate(&seeds[round % seeds.len()], &CONFIG_WORDS, &mut rng);
        tally(&mut counts, check_config(&doc, &format!("round {round}")));
    }
    // The mutants exercise both paths.
    assert!(
        counts.accepted > 100 && counts.rejected > 1000,
        "{counts:?}"
    );
}

/// Sizes, counts and seeds of every width: under raised limits only what cannot be
/// allocated is refused, and nothing overflows.
const HUGE: &[&str] = &[
    "4611686018427387904",
    "9223372036854775807",
    "140737488355328",
    "70368744177664",
    "1099511627776",
    "4294967296",
    "4294967295",
    "1000000000",
    "65536",
];

const SIZE_KEYS: &[&str] = &[
    "trials",
    "steps",
    "n",
    "k",
    "rows",
    "cols",
    "dim",
    "bootstrap",
    "calibration_trials",
    "window",
    "stride",
    "start",
    "end",
    "warm_up",
    "reconnect",
    "horizon",
    "v_at",
    "auc_end",
    "min_survivors",
    "count",
    "f",
];

#[test]
fn huge_integers_under_raised_limits_never_panic() {
    small_limits();
    let seeds = configs();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut counts = Counts::default();
    for round in 0..1_500 {
        let mut lines: Vec<String> = seeds[round % seeds.len()]
            .lines()
            .map(str::to_string)
            .collect();
        // One to three size keys set to huge values (inserted if absent from the line).
        for _ in 0..rng.random_range(1..=3) {
            let key = pick(&mut rng, SIZE_KEYS);
            let value = pick(&mut rng, HUGE);
            let at = lines
                .iter()
                .position(|l| l.split('=').next().is_some_and(|k| k.trim() == key));
            match at {
                Some(i) => lines[i] = format!("{key} = {value}"),
                None => {
                    let i = rng.random_range(0..=lines.len());
                    lines.insert(i, format!("{key} = {value}"));
                }
            }
        }
        let doc = lines.join("\n");
        tally(
            &mut counts,
            check_config(&doc, &format!("huge round {round}")),
        );
    }
    assert!(counts.rejected > 500, "{counts:?}");
}

/// A base config with one list made `len` entries long, as text.
fn with_long_list(base: &str, list: usize, len: usize) -> (String, &'static str) {
    let insert_before = |text: &str, at: &str, what: &str| {
        let i = text.find(at).unwrap_or(text.len());
        format!("{}{what}\n{}", &text[..i], &text[i..])
    };
    match list {
        0 => (
            insert_before(
                base,
                "[[method]]",
                &"[[method]]\nkind = \"huber\"\nc = 1.0\n".repeat(len),
            ),
            "method",
        ),
        1 => {
            let rows = vec!["[0.25, 0.75]"; len].join(", ");
            let text = base.replace("low = -0.5", &format!("states = [{rows}]"));
            (text.replace("high = 1.5", ""), "initial.states")
        }
        2 => {
            let edges: Vec<String> = (0..len).map(|i| format!("[{}, {}]", i % 4, 4)).collect();
            let text = base.replace(
                "kind = \"complete\"\nn = 5",
                &format!("kind = \"edges\"\nn = 5\nedges = [{}]", edges.join(", ")),
            );
            (text, "graph.edges")
        }
        3 => {
            let kappas: Vec<String> = (0..len).map(|k| format!("{}.5", k % 9)).collect();
            let sweep = format!("kappa_sweep = [{}]", kappas.join(", "));
            let text = if base.contains("kappa_sweep") {
                let start = base.find("kappa_sweep").unwrap();
                let end = start + base[start..].find('\n').unwrap();
                format!("{}{sweep}{}", &base[..start], &base[end..])
            } else if base.contains("[detection]") {
                base.replace("[detection]", &format!("[detection]\n{sweep}"))
            } else {
                format!("{base}\n[detection]\n{sweep}\n")
            };
            (text, "detection.kappa_sweep")
        }
        4 => {
            let mut scenarios = String::new();
            for s in 0..len {
                scenarios.push_str(&format!(
                    "[[detection.scenario]]\nlabel = \"fuzz{s}\"\nattack = {{ agents = [1], kind = \"frozen\", start = 20 }}\n"
                ));
            }
            let det = if base.contains("[detection]") {
                String::new()
            } else {
                "[detection]\n".into()
            };
            (
                insert_before(base, "[[method]]", &format!("{det}{scenarios}")),
                "detection.scenario",
            )
        }
        5 => {
            let trials = format!("trials = [{}]", vec!["0"; len].join(", "));
            let text = if base.contains("[trajectories]") {
                base.replace("trials = [0]", &trials)
            } else {
                insert_before(base, "[graph]", &format!("[trajectories]\n{trials}"))
            };
            (text, "trajectories.trials")
        }
        _ => {
            let agents: Vec<String> = (0..len).map(|a| (a % 5).to_string()).collect();
            let text = base.replacen(
                "agents = [2]",
                &format!("agents = [{}]", agents.join(", ")),
                1,
            );
            (text, "attack.agents")
        }
    }
}

#[test]
fn huge_lists_are_estimated_or_refused_by_their_length() {
    small_limits();
    let seeds = configs();
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let mut counts = Counts::default();
    // Every list at lengths below, at and beyond the longest allowed.
    let lengths = [50, 2_000, MAX_LIST_ENTRIES, MAX_LIST_ENTRIES + 1];
    for round in 0..7 * lengths.len() {
        let list = round % 7;
        let len = lengths[round / 7];
        let base = &seeds[rng.random_range(0..seeds.len())];
        let (doc, key) = with_long_list(base, list, len);
        let accepted = check_config(&doc, &format!("{key} of {len}"));
        tally(&mut counts, accepted);
        // Lists that do not grow with the graph are refused beyond their longest.
        let capped = matches!(
            key,
            "method" | "detection.kappa_sweep" | "detection.scenario" | "trajectories.trials"
        );
        if capped && len > MAX_LIST_ENTRIES {
            let e = ExperimentConfig::from_toml_str(&doc)
                .and_then(|c| c.check())
                .unwrap_err();
            assert_eq!(e.key, key, "{e}");
        }
    }
    assert!(counts.rejected > 10, "{counts:?}");
}

#[test]
fn long_keys_and_values_with_control_characters_give_short_lines() {
    small_limits();
    let seeds = configs();
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let pieces = [
        "\\n",
        "\\r\\n",
        "\\t",
        "\\u001b[2J",
        "\\u0000",
        "\\u2028",
        "x",
        "é",
        " ",
    ];
    let mut counts = Counts::default();
    for round in 0..400 {
        let len = [10, 100, 1_000, 100_000][rng.random_range(0..4)];
        let mut long = String::new();
        while long.len() < len {
            long.push_str(pick(&mut rng, &pieces));
            long.push_str(&"a".repeat(rng.random_range(0..20)));
        }
        let mut lines: Vec<String> = seeds[round % seeds.len()]
            .lines()
            .map(str::to_string)
            .collect();
        let i = rng.random_range(0..lines.len());
        match rng.random_range(0..4) {
            // A long quoted key.
            0 => lines.insert(i, format!("\"{long}\" = 1")),
            // A long bare key.
            1 => lines.insert(i, format!("{} = 1", "k".repeat(len))),
            // A long value of an existing key.
            2 => {
                if let Some((k, _)) = lines[i].split_once('=') {
                    lines[i] = format!("{k}= \"{long}\"");
                }
            }
            // A long name or label.
            _ => {
                let key = ["name", "label", "thresholds", "hallucination", "kind"]
                    [rng.random_range(0..5)];
                if let Some(l) = lines.iter_mut().find(|l| l.starts_with(key)) {
                    *l = format!("{key} = \"{long}\"");
                }
            }
        }
        let doc = lines.join("\n");
        tally(
            &mut counts,
            check_config(&doc, &format!("long round {round}")),
        );
    }
    assert!(counts.rejected > 200, "{counts:?}");
}

/// Parses, expands and builds one sweep-file text on `base`: no panic; every error one short
/// line. Small plans are built point by point and their first point checked.
fn check_sweep(doc: &str, base: &toml::Table, what: &str) -> bool {
    let shown: String = doc.chars().take(2000).collect();
    let result = catch_unwind(AssertUnwindSafe(|| {
        let file = match SweepFile::parse(doc) {
            Ok(f) => f,
            Err(e) => return Err((e.to_string(), e.key)),
        };
        let axes = expand_axes(file.axis.clone()).map_err(|e| (e.to_string(), e.key))?;
        let total: usize = axes.iter().map(|a| a.values.len()).product();
        if file.theory.is_some() || total > 64 {
            // A stability sweep's points are not experiment configs, and a large product
            // is only expanded: the documents of the first points are still built.
            let base = toml::Value::Table(base.clone());
            for p in product(&axes).iter().take(8) {
                sosh_config::sweep::point_document(&base, p).map_err(|e| (e.to_string(), e.key))?;
            }
            return Ok(false);
        }
        let plan = Plan::new(&file, base).map_err(|e| (e.to_string(), e.key))?;
        let first = &plan.configs[0];
        let estimate = first.estimate();
        assert!(
            estimate.memory_bytes.is_finite() && estimate.work.is_finite(),
            "{estimate:?}"
        );
        first.check().map_err(|e| (e.to_string(), e.key))?;
        Ok(true)
    }));
    match result {
        Err(_) => panic!("{what}: the sweep parser panicked on\n{shown}"),
        Ok(Err((msg, key))) => {
            assert_message(&msg, &key, doc);
            false
        }
        Ok(Ok(accepted)) => accepted,
    }
}

#[test]
fn mutants_of_the_shipped_sweep_files_never_panic() {
    small_limits();
    let base = sosh_sim::config::parse_table(&read("sweep_base.toml")).unwrap();
    let paper = sosh_sim::config::parse_table(&read("paper.toml")).unwrap();
    let files: Vec<(String, &toml::Table)> = [
        ("sweep_attack_n.toml", &base),
        ("sweep_gamma_m.toml", &base),
        ("sweep_kappa.toml", &base),
        ("bench_sweep.toml", &paper),
        ("gamma_sweep.toml", &paper),
    ]
    .into_iter()
    .map(|(f, b)| (read(f), b))
    .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(19);
    let mut counts = Counts::default();
    for round in 0..2_600 {
        let (text, base) = &files[round % files.len()];
        let doc = mutate(text, &SWEEP_WORDS, &mut rng);
        let accepted = check_sweep(&doc, base, &format!("sweep round {round}"));
        tally(&mut counts, accepted);
    }
    assert!(counts.rejected > 500, "{counts:?}");
}
