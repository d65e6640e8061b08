//! `cargo xtask bench`: the simulator against the NumPy peer (`bench/numpy_peer.py`) on
//! identical work in one invocation, per-core throughput at 10⁵ agents, parallel efficiency
//! and peak memory.
//!
//! Work is counted in edge-updates: one per directed link and step (agent `i` using
//! neighbour `j`'s value once), so `trials × steps × links` per method; for the SOSH pipeline
//! the same count is called link-steps (each also predicts, tests and may hallucinate).

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use sosh_config::workload_toml;
use sosh_sim::{Experiment, ExperimentConfig, Parallelism, run_all, run_trial_with};

/// Arguments of `cargo xtask bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// A representative subset in well under a minute.
    #[arg(long)]
    pub(crate) quick: bool,
    /// Skip the NumPy peer (and the Python package's row).
    #[arg(long)]
    pub(crate) no_peer: bool,
    /// Internal: run one memory workload in this process and print its peak RSS.
    #[arg(long, hide = true)]
    child: Option<String>,
    /// Internal: time one per-core row `graph:n:steps:method` (graph `ring`, `rgg` or
    /// `paper`, which runs configs/paper.toml; the method may end in `+loss`, 10% packet
    /// loss, or `+double`, double integrators) and print it; `sweep` prints the sweep rows.
    #[arg(long, hide = true)]
    row: Option<String>,
}

impl BenchArgs {
    /// Whether this is one of the bench's own child processes (a memory workload or a row).
    pub(crate) fn is_internal(&self) -> bool {
        self.child.is_some() || self.row.is_some()
    }
}

fn method_table(name: &str) -> &'static str {
    match name {
        "none" => "[[method]]\nkind = \"none\"\n",
        "huber" => "[[method]]\nkind = \"huber\"\nc = 1.0\n",
        "wmsr_standard" => "[[method]]\nkind = \"wmsr\"\nf = 1\nvariant = \"standard\"\n",
        "wmsr_standard_f2" => "[[method]]\nkind = \"wmsr\"\nf = 2\nvariant = \"standard\"\n",
        "sosh_nominal" => {
            "[detection]\npredictor = \"nominal\"\nkappa = 3.0\nthresholds = \"inline\"\n\
             calibration_trials = 1\nwarm_up = 5\n\
             [[method]]\nkind = \"sosh\"\nhallucination = \"nominal\"\n"
        }
        other => panic!("no bench method {other}"),
    }
}

/// The sections a method's `+model` suffix adds to a workload on `graph`: `loss` (10%
/// packet loss per link and step, held values), `double` (double integrators, k_v = 2) or
/// `switch` (a ring lattice `graph` of k = 5 switching every 10 steps between itself and its
/// k = 3 sublattice).
fn model_section(model: &str, graph: &str) -> Result<String> {
    Ok(match model {
        "loss" => "[network]\nloss = 0.1\n".into(),
        "double" => "[dynamics]\nkind = \"double\"\nk_v = 2.0\n".into(),
        "switch" => {
            let inline = |g: &str| format!("{{ {} }}", g.replace('\n', ", "));
            let sub = graph.replace("k = 5", "k = 3");
            if sub == graph {
                bail!("the switch model needs a ring lattice of k = 5");
            }
            format!(
                "[network.switching]\nperiod = 10\ngraphs = [{}, {}]\n",
                inline(graph),
                inline(&sub)
            )
        }
        other => bail!("no bench model {other} (loss, double or switch)"),
    })
}

fn experiment(graph: &str, steps: usize, trials: usize, methods: &[&str]) -> Result<Experiment> {
    let mut m = String::new();
    for spec in methods {
        let mut parts = spec.split('+');
        m.push_str(method_table(parts.next().unwrap_or_default()));
        for model in parts {
            m.push_str(&model_section(model, graph)?);
        }
    }
    Ok(
        ExperimentConfig::from_toml_str(&workload_toml(graph, steps, trials, &m))?
            .validate()?
            .calibrate()?,
    )
}

fn ring(n: usize, k: usize) -> String {
    format!("kind = \"circulant\"\nn = {n}\nk = {k}")
}

/// A random geometric graph of mean degree about 10 away from the border.
fn rgg(n: usize) -> String {
    let radius = (10.0 / (std::f64::consts::PI * n as f64)).sqrt();
    format!("kind = \"random_geometric\"\nn = {n}\nradius = {radius}\nseed = 7")
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
}

/// Edge-updates actually simulated (diverged trials count the steps they ran; on a
/// switching network, the links of each step's graph).
fn edge_updates(exp: &Experiment, outcomes: &[sosh_sim::TrialOutcome]) -> f64 {
    let links = 2.0 * exp.graph.n_edges() as f64;
    outcomes
        .iter()
        .map(|o| {
            let steps = o.curve.len() - 1;
            match &exp.switching {
                None => steps as f64 * links,
                Some(model) => {
                    let e = exp.graph.csr().1.len();
                    let per_graph: Vec<usize> = (0..model.len())
                        .map(|g| (0..e).filter(|&l| model.present(g, l)).count())
                        .collect();
                    let mut state = model.trial(exp.config.seed, o.trial);
                    (0..steps).map(|k| per_graph[state.advance(k)] as f64).sum()
                }
            }
        })
        .sum()
}

/// Median of `reps` wall times of `f`.
fn median_time(reps: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..reps)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

/// Times `one` and `many` (the same work on 1 and on `threads` threads) `reps` times each,
/// alternately so that both see the same drift of a shared machine, and prints a row of the
/// efficiency table: the median times, their speed-up and efficiency, and the range of the
/// speed-ups of the individual pairs.
fn efficiency_row(
    label: &str,
    reps: usize,
    threads: usize,
    mut one: impl FnMut(),
    mut many: impl FnMut(),
) {
    let time = |f: &mut dyn FnMut()| {
        let s = Instant::now();
        f();
        s.elapsed().as_secs_f64()
    };
    // One untimed pair first, so the pool's threads (and an idle vCPU) are awake.
    one();
    many();
    let (mut t1, mut tn): (Vec<f64>, Vec<f64>) =
        (0..reps).map(|_| (time(&mut one), time(&mut many))).unzip();
    let mut pairs: Vec<f64> = t1.iter().zip(&tn).map(|(a, b)| a / b).collect();
    for v in [&mut t1, &mut tn, &mut pairs] {
        v.sort_by(f64::total_cmp);
    }
    let (m1, mn) = (t1[reps / 2], tn[reps / 2]);
    sosh_cli::say!(
        "| {label} | {m1:.3} | {mn:.3} | {:.2} | {:.0}% | {:.2}–{:.2} |",
        m1 / mn,
        100.0 * m1 / mn / threads as f64,
        pairs[0],
        pairs[reps - 1]
    );
}

struct Peer {
    python: Option<PathBuf>,
    script: PathBuf,
}

impl Peer {
    fn find(disabled: bool) -> Self {
        let script = PathBuf::from("bench/numpy_peer.py");
        let python = (!disabled && script.exists())
            .then(|| {
                Command::new("python3")
                    .args(["-c", "import numpy"])
                    .output()
                    .ok()
                    .filter(|o| o.status.success())
                    .map(|_| PathBuf::from("python3"))
            })
            .flatten();
        if python.is_none() && !disabled {
            sosh_cli::say!(
                "note: NumPy peer skipped (needs python3 with numpy: `pip install -r bench/requirements.txt`)"
            );
        }
        Self { python, script }
    }

    /// Seconds per method of the peer on a workload, or `None` when skipped.
    fn run(&self, args: &[String]) -> Result<Option<Vec<(String, f64, f64)>>> {
        let Some(py) = &self.python else {
            return Ok(None);
        };
        let out = Command::new(py)
            .arg(&self.script)
            .args(args)
            .output()
            .context("running the NumPy peer")?;
        if !out.status.success() {
            bail!(
                "NumPy peer failed: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        let mut rows = Vec::new();
        for line in String::from_utf8_lossy(&out.stdout).lines() {
            let v: serde_json::Value = serde_json::from_str(line).context("peer output")?;
            rows.push((
                v["method"].as_str().unwrap_or("?").to_string(),
                v["seconds"].as_f64().unwrap_or(f64::NAN),
                v["edge_updates"].as_f64().unwrap_or(f64::NAN),
            ));
        }
        Ok(Some(rows))
    }
}

/// Bytes a no-mitigation edge-update streams on a ring lattice of degree 10 in the present
/// layout (see the limit section of the run).
const BYTES_PER_EDGE_UPDATE: f64 = 7.6;

/// How the kernel of `method` runs on `graph` (the bench's per-core rows).
fn kernel_shape(graph: &str, method: &str) -> &'static str {
    match (graph, method) {
        ("ring", "none" | "huber" | "wmsr_standard") => "4 agents side by side",
        (_, "none" | "huber" | "wmsr_standard") => {
            "4 side by side where their degrees agree, else one by one"
        }
        (_, "wmsr_standard_f2") => "one agent at a time, selection networks",
        _ => "per link (pipeline)",
    }
}

fn rate(x: f64) -> String {
    format!("{x:.2e}")
}

fn header(title: &str) {
    sosh_cli::say!("\n## {title}\n");
}

/// Runs `cargo xtask bench`.
pub fn run(args: BenchArgs) -> Result<()> {
    if let Some(spec) = &args.child {
        return child(spec);
    }
    if let Some(spec) = &args.row {
        return row(spec);
    }
    let quick = args.quick;
    let peer = Peer::find(args.no_peer);
    let threads = rayon::current_num_threads();
    sosh_cli::say!(
        "# sosh bench{} ({threads} threads available)",
        if quick { " --quick" } else { "" }
    );

    // 1. The documented command on the 10⁴-agent ring lattice, whole process.
    let (steps, trials) = if quick { (50, 1) } else { (200, 4) };
    header(&format!(
        "`cargo xtask run`, ring lattice n = 10⁴ (k = 5, degree 10), {steps} steps, {trials} trials × {{none, huber, wmsr_standard}}"
    ));
    let methods = ["none", "huber", "wmsr_standard"];
    let ms: String = methods.iter().map(|m| method_table(m)).collect();
    let dir = std::env::temp_dir().join(format!("sosh-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let cfg = dir.join("ring10k.toml");
    std::fs::write(&cfg, workload_toml(&ring(10_000, 5), steps, trials, &ms))?;
    let exe = std::env::current_exe()?;
    let ours = median_time(1, || {
        let st = Command::new(&exe)
            .arg("run")
            .arg(&cfg)
            .arg("--out")
            .arg(dir.join("out"))
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status();
        assert!(st.is_ok_and(|s| s.success()), "bench run failed");
    });
    let work = (trials * steps * 100_000 * methods.len()) as f64;
    let peer_rows = peer.run(&[
        "ring10k".into(),
        "--n".into(),
        "10000".into(),
        "--k".into(),
        "5".into(),
        "--steps".into(),
        steps.to_string(),
        "--trials".into(),
        trials.to_string(),
        "--methods".into(),
        methods.join(","),
    ])?;
    sosh_cli::say!("| | wall [s] | edge-updates/s | ratio |\n|---|---|---|---|");
    sosh_cli::say!(
        "| sosh (whole process, writes parquet + figures) | {ours:.3} | {} | |",
        rate(work / ours)
    );
    if let Some(rows) = &peer_rows {
        let t: f64 = rows.iter().map(|r| r.1).sum();
        sosh_cli::say!(
            "| NumPy peer (simulation only) | {t:.3} | {} | {:.1}× |",
            rate(work / t),
            t / ours
        );
    }
    let _ = std::fs::remove_dir_all(&dir);

    // 2. The paper's whole experiment (Table I): 7 methods × 30 trials.
    header(
        "The paper's experiment: configs/paper.toml, 7 methods × 30 trials × 200 steps (simulation)",
    );
    let paper = ExperimentConfig::load(Path::new("configs/paper.toml"))?.validate()?;
    let reps = if quick { 5 } else { 21 };
    let ours = median_time(reps, || {
        std::hint::black_box(run_all(&paper, &|| {}));
    });
    let names: Vec<String> = paper.methods.iter().map(|m| m.name()).collect();
    let peer_rows = peer.run(&[
        "paper".into(),
        "--graph".into(),
        "complete".into(),
        "--n".into(),
        "5".into(),
        "--steps".into(),
        "200".into(),
        "--trials".into(),
        "30".into(),
        "--methods".into(),
        names.join(","),
    ])?;
    let work = (30 * 200 * 20 * names.len()) as f64;
    sosh_cli::say!("| | wall [s] | edge-updates/s | ratio |\n|---|---|---|---|");
    sosh_cli::say!(
        "| sosh run_all (median of {reps}) | {ours:.5} | {} | |",
        rate(work / ours)
    );
    if let Some(rows) = &peer_rows {
        let t: f64 = rows.iter().map(|r| r.1).sum();
        sosh_cli::say!(
            "| NumPy peer | {t:.3} | {} | {:.0}× |",
            rate(work / t),
            t / ours
        );
    }

    // 3. Per-core throughput at 10⁵ agents.
    let steps = if quick { 50 } else { 200 };
    header(&format!(
        "Per core: n = 10⁵, degree ≈ 10, {steps} steps, formation error every step, 1 thread"
    ));
    sosh_cli::say!(
        "| graph | method | kernel shape | wall [s] | edge-updates/s | NumPy peer edge-updates/s | ratio |\n|---|---|---|---|---|---|---|"
    );
    let one = pool(1);
    let graphs: Vec<(&str, String)> = if quick {
        vec![("ring", ring(100_000, 5))]
    } else {
        vec![("ring", ring(100_000, 5)), ("rgg", rgg(100_000))]
    };
    let bench_methods = [
        "none",
        "huber",
        "wmsr_standard",
        "wmsr_standard_f2",
        "sosh_nominal",
    ];
    let mut none_rate = None;
    for (gname, g) in &graphs {
        for m in bench_methods {
            let exp = experiment(g, steps, 1, &[m])?;
            let mut out = Vec::new();
            let t = median_time(if quick { 1 } else { 3 }, || {
                out = one.install(|| run_all(&exp, &|| {}));
            });
            let work = edge_updates(&exp, &out);
            let peer_rate = if *gname == "ring" && m != "sosh_nominal" && m != "wmsr_standard_f2" {
                peer.run(&[
                    "ring1e5".into(),
                    "--n".into(),
                    "100000".into(),
                    "--k".into(),
                    "5".into(),
                    "--steps".into(),
                    "10".into(),
                    "--trials".into(),
                    "1".into(),
                    "--methods".into(),
                    m.into(),
                ])?
                .map(|r| r[0].2 / r[0].1)
            } else {
                None
            };
            let ours_rate = work / t;
            if *gname == "ring" && m == "none" {
                none_rate = Some(ours_rate);
            }
            sosh_cli::say!(
                "| {gname} | {m} | {} | {t:.3} | {} | {} | {} |",
                kernel_shape(gname, m),
                rate(ours_rate),
                peer_rate.map_or("–".into(), rate),
                peer_rate.map_or("–".into(), |p| format!("{:.0}×", ours_rate / p)),
            );
        }
    }

    // 3a. Early steps against late ones: W-MSR's rate over a short trial and a long one.
    header("W-MSR (F = 1) over 20 steps against 200: ring n = 10⁵, 1 thread");
    sosh_cli::say!("| steps | wall [s] | edge-updates/s |\n|---|---|---|");
    let mut rates = Vec::new();
    for steps in [20, 200] {
        let exp = experiment(&ring(100_000, 5), steps, 1, &["wmsr_standard"])?;
        let mut out = Vec::new();
        let t = median_time(if quick { 3 } else { 5 }, || {
            out = one.install(|| run_all(&exp, &|| {}));
        });
        let r = edge_updates(&exp, &out) / t;
        rates.push(r);
        sosh_cli::say!("| {steps} | {t:.3} | {} |", rate(r));
    }
    sosh_cli::say!(
        "\nThe 20-step rate is {:.0}% of the 200-step rate.",
        100.0 * rates[0] / rates[1]
    );

    // 3a'. Networks and dynamics: lossy links and double integrators against the static
    // single-integrator row of the same method, timed alternately in this run.
    networks_and_dynamics(&one, steps, quick)?;

    // 3b. Time against N·degree: the no-mitigation kernel on ring lattices of growing size.
    header("Time against N·degree: ring lattices (degree 10), none, 1 thread");
    sosh_cli::say!(
        "| agents | links | steps | wall [s] | ns per edge-update |\n|---|---|---|---|---|"
    );
    let sizes: &[usize] = if quick {
        &[1_000, 10_000, 100_000]
    } else {
        &[1_000, 10_000, 100_000, 300_000]
    };
    for &n in sizes {
        let steps = (2_000_000_000 / (10 * n)).clamp(20, 2000);
        let exp = experiment(&ring(n, 5), steps, 1, &["none"])?;
        let mut out = Vec::new();
        let t = median_time(3, || {
            out = one.install(|| run_all(&exp, &|| {}));
        });
        let work = edge_updates(&exp, &out);
        sosh_cli::say!(
            "| {n} | {} | {steps} | {t:.3} | {:.2} |",
            2 * exp.graph.n_edges(),
            1e9 * t / work
        );
    }

    // 4. Parallel efficiency on the available threads.
    let reps = if quick { 5 } else { 11 };
    header(&format!(
        "Parallel efficiency (1 vs {threads} threads, medians of {reps} alternating runs)"
    ));
    sosh_cli::say!(
        "| split | workload | 1 thread [s] | {threads} threads [s] | speed-up | efficiency | \
         speed-up of single pairs |\n|---|---|---|---|---|---|---|"
    );
    let many = pool(threads);
    let trials = if quick { 4 } else { 8 };
    let tp = experiment(
        &ring(10_000, 5),
        if quick { 50 } else { 200 },
        trials,
        &["none"],
    )?;
    efficiency_row(
        &format!("trials | ring n = 10⁴, {trials} trials, none"),
        reps,
        threads,
        || {
            std::hint::black_box(one.install(|| run_all(&tp, &|| {})));
        },
        || {
            std::hint::black_box(many.install(|| run_all(&tp, &|| {})));
        },
    );
    let ap = experiment(
        &ring(100_000, 5),
        if quick { 50 } else { 200 },
        1,
        &["none", "huber", "wmsr_standard"],
    )?;
    for m in 0..ap.methods.len() {
        efficiency_row(
            &format!("agents | ring n = 10⁵, 1 trial, {}", ap.methods[m].name()),
            reps,
            threads,
            || {
                std::hint::black_box(
                    one.install(|| run_trial_with(&ap, m, 0, Parallelism::Agents)),
                );
            },
            || {
                std::hint::black_box(
                    many.install(|| run_trial_with(&ap, m, 0, Parallelism::Agents)),
                );
            },
        );
    }

    // 5. The machine's limit: streaming read bandwidth, and what a kernel must move.
    header("Limit: streaming read bandwidth of this machine (one thread)");
    let words = if quick { 1 << 24 } else { 1 << 25 };
    let buf: Vec<f64> = (0..words).map(|i| i as f64).collect();
    // Eight independent sums, so the loop waits on memory, not on one chain of additions.
    let t = median_time(5, || {
        let mut acc = [0.0f64; 8];
        for c in buf.chunks_exact(8) {
            for (a, v) in acc.iter_mut().zip(c) {
                *a += v;
            }
        }
        std::hint::black_box(acc);
    });
    let gbs = (words * 8) as f64 / t / 1e9;
    drop(buf);
    let bound = gbs * 1e9 / BYTES_PER_EDGE_UPDATE;
    sosh_cli::say!(
        "{gbs:.1} GB/s read over {} MB. A no-mitigation edge-update on a ring lattice streams \
         about {BYTES_PER_EDGE_UPDATE} bytes (its 4-byte neighbour index, plus per agent its state read once (the \
         second pass of V[k] reads the chunk just before the update does), its 4-byte offset \
         and the new state written: 36 bytes over 10 links; neighbours' states are cache hits \
         and the position is read only near the divergence bound), so memory bounds it at {} \
         edge-updates/s per core.\n",
        words * 8 / (1 << 20),
        rate(bound)
    );
    sosh_cli::say!(
        "| agents | steps | none, edge-updates/s | bound | fraction of the bound |\n|---|---|---|---|---|"
    );
    let big_steps = if quick { 20 } else { 50 };
    for (n, steps, measured) in [(100_000, steps, none_rate), (1_000_000, big_steps, None)] {
        let r = match measured {
            Some(r) => r,
            None => {
                let exp = experiment(&ring(n, 5), steps, 1, &["none"])?;
                let mut out = Vec::new();
                let t = median_time(3, || {
                    out = one.install(|| run_all(&exp, &|| {}));
                });
                edge_updates(&exp, &out) / t
            }
        };
        sosh_cli::say!(
            "| {n} | {steps} | {} | {} | {:.0}% |",
            rate(r),
            rate(bound),
            100.0 * r / bound
        );
    }

    // 6. Peak memory, each in a fresh process.
    header("Peak memory of one trial (fresh process, VmHWM) and its estimate");
    sosh_cli::say!(
        "| workload | peak RSS [MB] | program [MB] | estimate [MB] | (program + estimate) / peak | bytes per link |\n|---|---|---|---|---|---|"
    );
    let cases: &[&str] = if quick {
        &["ring:100000:1000:none"]
    } else {
        &[
            "ring:10000:1000:none",
            "ring:10000:10000:none",
            "ring:100000:1000:none",
            "ring:100000:10000:none",
            "ring:100000:10000:wmsr_standard",
            "ring:1000000:200:none",
            "ring:10000000:200:none",
            "ring:100000:200:sosh_nominal",
            "complete:500:3:sosh_nominal",
            "complete:2000:3:sosh_nominal",
        ]
    };
    for case in cases {
        let out = Command::new(&exe)
            .args(["bench", "--child", case])
            .output()
            .context("memory child")?;
        let text = String::from_utf8_lossy(&out.stdout);
        let row = text.trim();
        if !out.status.success() || row.is_empty() {
            sosh_cli::say!(
                "| {case} | failed: {} |",
                String::from_utf8_lossy(&out.stderr).trim()
            );
        } else {
            sosh_cli::say!("| {case} | {row} |");
        }
        std::io::stdout().flush()?;
    }

    // 7. Sweeps of the paper's setup.
    sweep_rows(quick)?;
    Ok(())
}

/// A `kB` field of `/proc/self/status`, in bytes.
fn status_bytes(key: &str) -> Result<f64> {
    let status = std::fs::read_to_string("/proc/self/status").context("/proc/self/status")?;
    status
        .lines()
        .find_map(|l| l.strip_prefix(key))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse::<f64>().ok())
        .map(|kb| kb * 1024.0)
        .with_context(|| key.to_string())
}

/// One memory workload `graph:n:steps:method` in this process; prints the cells of its row:
/// peak RSS, the program's RSS before the workload, the estimate validation checks, their
/// ratio, and the peak per directed link (MB are 10⁶ bytes).
fn child(spec: &str) -> Result<()> {
    let parts: Vec<&str> = spec.split(':').collect();
    let [graph, n, steps, method] = parts[..] else {
        bail!("--child: expected graph:n:steps:method, got {spec}");
    };
    let program = status_bytes("VmRSS:")?;
    let n: usize = n.parse()?;
    let steps: usize = steps.parse()?;
    let g = match graph {
        "ring" => ring(n, 5),
        "complete" => format!("kind = \"complete\"\nn = {n}"),
        other => bail!("--child: unknown graph {other}"),
    };
    let mut text = workload_toml(&g, steps, 1, method_table(method));
    if method == "sosh_nominal" {
        text = text.replace("warm_up = 5", &format!("warm_up = {}", (steps / 2).min(5)));
    }
    let config = ExperimentConfig::from_toml_str(&text)?;
    let estimate = config.estimate().memory_bytes;
    let exp = config.validate()?.calibrate()?;
    std::hint::black_box(pool(1).install(|| run_all(&exp, &|| {})));
    let peak = status_bytes("VmHWM:")?;
    let links = 2 * exp.graph.n_edges();
    sosh_cli::say!(
        "{:.1} | {:.1} | {:.1} | {:.2} | {:.1}",
        peak / 1e6,
        program / 1e6,
        estimate / 1e6,
        (program + estimate) / peak,
        peak / links as f64
    );
    Ok(())
}

/// Per core on a 10⁵-agent ring (degree 10, 2-D): each method static, with 10% packet loss,
/// with double integrators and on a switching network (the ring and its k = 3 sublattice,
/// every 10 steps; its rate counts the links of each step's graph), the four timed alternately (median of 3, one of each per
/// round, so all see the same drift of a shared machine); the ratios are against the static
/// row of the same method.
fn networks_and_dynamics(one: &rayon::ThreadPool, steps: usize, quick: bool) -> Result<()> {
    header(&format!(
        "Networks and dynamics: ring n = 10⁵ (degree 10), {steps} steps, 1 thread, against the static single-integrator row"
    ));
    sosh_cli::say!(
        "| method | static edge-updates/s | 10% loss | ratio | double integrators | ratio | switching | ratio |\n|---|---|---|---|---|---|---|---|"
    );
    let methods: &[&str] = if quick {
        &["none", "wmsr_standard"]
    } else {
        &["none", "huber", "wmsr_standard", "sosh_nominal"]
    };
    let reps = if quick { 1 } else { 3 };
    for &m in methods {
        let variants = [
            m.to_string(),
            format!("{m}+loss"),
            format!("{m}+double"),
            format!("{m}+switch"),
        ];
        let exps = variants
            .iter()
            .map(|v| experiment(&ring(100_000, 5), steps, 1, &[v]))
            .collect::<Result<Vec<_>>>()?;
        let mut times = vec![Vec::new(); exps.len()];
        let mut work = vec![0.0; exps.len()];
        for _ in 0..reps {
            for (e, exp) in exps.iter().enumerate() {
                let s = Instant::now();
                let out = one.install(|| run_all(exp, &|| {}));
                times[e].push(s.elapsed().as_secs_f64());
                work[e] = edge_updates(exp, &out);
            }
        }
        let rates: Vec<f64> = times
            .iter_mut()
            .zip(&work)
            .map(|(t, w)| {
                t.sort_by(f64::total_cmp);
                w / t[t.len() / 2]
            })
            .collect();
        sosh_cli::say!(
            "| {m} | {} | {} | {:.2} | {} | {:.2} | {} | {:.2} |",
            rate(rates[0]),
            rate(rates[1]),
            rates[1] / rates[0],
            rate(rates[2]),
            rates[2] / rates[0],
            rate(rates[3]),
            rates[3] / rates[0],
        );
    }
    sosh_cli::say!(
        "\nThe pipeline runs lossy links and switching networks through its per-agent rules (its kernel does not take them)."
    );
    Ok(())
}

/// One timed workload `graph:n:steps:method` (median of 5, one thread; `paper` on the
/// available threads, median of 21).
fn row(spec: &str) -> Result<()> {
    if spec == "sweep" {
        return sweep_rows(false);
    }
    let parts: Vec<&str> = spec.split(':').collect();
    let [graph, n, steps, method] = parts[..] else {
        bail!("--row: expected graph:n:steps:method, got {spec}");
    };
    if graph == "paper" {
        let paper = ExperimentConfig::load(Path::new("configs/paper.toml"))?.validate()?;
        let t = median_time(21, || {
            std::hint::black_box(run_all(&paper, &|| {}));
        });
        sosh_cli::say!("paper run_all: {t:.5} s");
        let one = pool(1);
        for m in 0..paper.methods.len() {
            let t = median_time(21, || {
                one.install(|| {
                    for trial in 0..paper.config.trials {
                        std::hint::black_box(run_trial_with(&paper, m, trial, Parallelism::Serial));
                    }
                })
            });
            sosh_cli::say!(
                "  {}: {:.2} µs per trial, 1 thread",
                paper.methods[m].name(),
                1e6 * t / paper.config.trials as f64
            );
        }
        return Ok(());
    }
    let n: usize = n.parse()?;
    let steps: usize = steps.parse()?;
    let g = match graph {
        "ring" => ring(n, 5),
        "rgg" => rgg(n),
        other => bail!("--row: unknown graph {other}"),
    };
    let exp = experiment(&g, steps, 1, &[method])?;
    let one = pool(1);
    let mut out = Vec::new();
    let t = median_time(5, || {
        out = one.install(|| run_all(&exp, &|| {}));
    });
    sosh_cli::say!(
        "{spec}: {t:.3} s, {} per second",
        rate(edge_updates(&exp, &out) / t)
    );
    Ok(())
}

/// A 200-point sweep of the paper's setup: `configs/bench_sweep.toml` (bias magnitude ×
/// Δt, seven methods × 30 trials of 200 steps per point) with its Δt axis cut to two values,
/// run and summarised in this process as `cargo xtask sweep` does before it writes, on the
/// available threads. Points per second with the bench file's 200 resamples and with
/// paper.toml's 2000, and the share of the summaries (bootstrap, metrics, spreads), timed on
/// the same records.
fn sweep_rows(quick: bool) -> Result<()> {
    use sosh_study::TrialRecord;
    header(
        "Sweeps: 200 points of configs/bench_sweep.toml (100 bias magnitudes × 2 Δt), 7 methods × 30 trials × 200 steps per point",
    );
    let full = std::fs::read_to_string("configs/bench_sweep.toml")?;
    let cut = full.replace(
        "range = { start = 0.01, stop = 0.1, num = 100 }",
        "range = { start = 0.01, stop = 0.1, num = 2 }",
    );
    if cut == full {
        bail!("configs/bench_sweep.toml: no Δt axis of 100 values to cut");
    }
    let base = std::fs::read_to_string("configs/paper.toml")?;
    let reps = if quick { 3 } else { 11 };
    sosh_cli::say!(
        "| bootstrap resamples | sweep wall [s] (median of {reps}) | points/s | summaries alone [s] | summaries' share |\n|---|---|---|---|---|"
    );
    for resamples in [200, 2000] {
        let text = cut.replace(
            "\"metrics.bootstrap\" = 200",
            &format!("\"metrics.bootstrap\" = {resamples}"),
        );
        let src = sosh_study::Source::from_texts("bench_sweep", &text, &base)?;
        let exps = src.validate(&|| {})?;
        let slices = src.slices(&exps, sosh_study::Shard::ALL);
        let points = exps.len();
        let t = median_time(reps, || {
            std::hint::black_box(sosh_study::run_summaries(&exps, &slices, &|| {}).expect("sweep"));
        });
        let mut by_point: Vec<Vec<TrialRecord>> = vec![Vec::new(); points];
        for r in sosh_study::run_records(&exps, &slices, &|| {}) {
            by_point[r.point].push(r);
        }
        let s = median_time(reps, || {
            std::hint::black_box(sosh_study::summarize_all(&exps, &by_point).expect("summaries"));
        });
        sosh_cli::say!(
            "| {resamples} | {t:.3} | {:.0} | {s:.3} | {:.0}% |",
            points as f64 / t,
            100.0 * s / t
        );
    }
    Ok(())
}
