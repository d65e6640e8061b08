//! Single rows (`--row`), the child processes that measure peak memory, the networks and
//! dynamics table, and the sweep rows.

use super::*;
use sosh_sim::{Resources, Validate};

/// A `kB` field of `/proc/self/status`, in bytes.
pub(super) fn status_bytes(key: &str) -> Result<f64> {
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
pub(super) fn child(spec: &str) -> Result<()> {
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
pub(super) fn networks_and_dynamics(
    one: &rayon::ThreadPool,
    steps: usize,
    quick: bool,
) -> Result<()> {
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
pub(super) fn row(spec: &str) -> Result<()> {
    if spec == "sweep" {
        return sweep_rows(false);
    }
    if spec == "proximity" {
        return proximity_rows(false);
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
pub(super) fn sweep_rows(quick: bool) -> Result<()> {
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
