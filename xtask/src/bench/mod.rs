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

mod peer;
mod rows;
mod workloads;

use peer::*;
use rows::*;
use workloads::*;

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
