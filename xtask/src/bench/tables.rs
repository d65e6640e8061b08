//! The report's tables, one function per section: each prints its header and its rows.

use sosh_sim::Validate;
use std::io::Write as _;
use std::path::Path;
use std::process::Command;

use anyhow::{Context, Result};
use sosh_config::workload_toml;
use sosh_sim::{ExperimentConfig, Parallelism, run_all, run_trial_with};

use super::peer::Peer;
use super::workloads::{
    BYTES_PER_EDGE_UPDATE, edge_updates, efficiency_row, experiment, header, kernel_shape,
    median_time, method_table, pool, rate, rgg, ring,
};

/// The per-core runs go through `run_all` on the one-thread pool.
fn run_on(one: &rayon::ThreadPool, exp: &sosh_sim::Experiment) -> Vec<sosh_sim::TrialOutcome> {
    one.install(|| run_all(exp, &|| {}))
}

/// Section 1: the documented command on the 10⁴-agent ring lattice, whole process, against
/// the peer's simulation of the same work.
pub(super) fn whole_process(peer: &Peer, quick: bool) -> Result<()> {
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
    Ok(())
}

/// Section 2: the paper's whole experiment (Table I), 7 methods × 30 trials.
pub(super) fn paper_experiment(peer: &Peer, quick: bool) -> Result<()> {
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
    Ok(())
}

/// Section 3: per-core throughput at 10⁵ agents, per graph and method, beside the peer's on
/// the ring. Returns the no-mitigation rate on the ring, which section 5 compares with the
/// memory bound.
pub(super) fn per_core(
    peer: &Peer,
    one: &rayon::ThreadPool,
    steps: usize,
    quick: bool,
) -> Result<Option<f64>> {
    header(&format!(
        "Per core: n = 10⁵, degree ≈ 10, {steps} steps, formation error every step, 1 thread"
    ));
    sosh_cli::say!(
        "| graph | method | kernel shape | wall [s] | edge-updates/s | NumPy peer edge-updates/s | ratio |\n|---|---|---|---|---|---|---|"
    );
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
                out = run_on(one, &exp);
            });
            let work = edge_updates(&exp, &out);
            let peer_rate = if *gname == "ring" && m != "sosh_nominal" && m != "wmsr_standard_f2" {
                peer_ring_rate(peer, m)?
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
    Ok(none_rate)
}

/// The peer's edge-updates per second for `method` on the 10⁵-agent ring (10 steps, 1 trial),
/// or `None` when the peer is skipped.
fn peer_ring_rate(peer: &Peer, method: &str) -> Result<Option<f64>> {
    Ok(peer
        .run(&[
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
            method.into(),
        ])?
        .map(|r| r[0].2 / r[0].1))
}

/// Section 3a: early steps against late ones, W-MSR's rate over a short trial and a long one.
pub(super) fn early_and_late_steps(one: &rayon::ThreadPool, quick: bool) -> Result<()> {
    header("W-MSR (F = 1) over 20 steps against 200: ring n = 10⁵, 1 thread");
    sosh_cli::say!("| steps | wall [s] | edge-updates/s |\n|---|---|---|");
    let mut rates = Vec::new();
    for steps in [20, 200] {
        let exp = experiment(&ring(100_000, 5), steps, 1, &["wmsr_standard"])?;
        let mut out = Vec::new();
        let t = median_time(if quick { 3 } else { 5 }, || {
            out = run_on(one, &exp);
        });
        let r = edge_updates(&exp, &out) / t;
        rates.push(r);
        sosh_cli::say!("| {steps} | {t:.3} | {} |", rate(r));
    }
    sosh_cli::say!(
        "\nThe 20-step rate is {:.0}% of the 200-step rate.",
        100.0 * rates[0] / rates[1]
    );
    Ok(())
}

/// Section 3b: time against N·degree, the no-mitigation kernel on ring lattices of growing
/// size.
pub(super) fn time_against_size(one: &rayon::ThreadPool, quick: bool) -> Result<()> {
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
            out = run_on(one, &exp);
        });
        let work = edge_updates(&exp, &out);
        sosh_cli::say!(
            "| {n} | {} | {steps} | {t:.3} | {:.2} |",
            2 * exp.graph.n_edges(),
            1e9 * t / work
        );
    }
    Ok(())
}

/// Section 4: parallel efficiency on the available threads, over trials and over agents.
pub(super) fn parallel_efficiency(
    one: &rayon::ThreadPool,
    threads: usize,
    quick: bool,
) -> Result<()> {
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
    Ok(())
}

/// Section 5: the machine's limit, streaming read bandwidth, and the fraction of the bound it
/// sets that the no-mitigation kernel reaches (`none_rate` from section 3, measured again
/// when absent).
pub(super) fn bandwidth_limit(
    one: &rayon::ThreadPool,
    steps: usize,
    none_rate: Option<f64>,
    quick: bool,
) -> Result<()> {
    header("Limit: streaming read bandwidth of this machine (one thread)");
    let words = if quick { 1 << 24 } else { 1 << 25 };
    let gbs = read_bandwidth(words);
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
                    out = run_on(one, &exp);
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
    Ok(())
}

/// GB/s of one thread summing `words` f64 values (median of 5).
fn read_bandwidth(words: usize) -> f64 {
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
    (words * 8) as f64 / t / 1e9
}

/// Section 6: peak memory of one trial, each workload in a fresh process.
pub(super) fn peak_memory(quick: bool) -> Result<()> {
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
    let exe = std::env::current_exe()?;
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
    Ok(())
}
