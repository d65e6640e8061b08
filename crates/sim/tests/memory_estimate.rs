//! The memory estimate against the measured peak: each workload runs in a fresh process (this
//! test binary again, with `SOSH_MEMORY_CHILD` naming the workload), which validates,
//! calibrates and runs it, summarises the outcomes and records the config's trajectories,
//! then reads its own peak resident set (`VmHWM` in `/proc/self/status`). The estimate that
//! validation checks ([`Resources::estimate`](sosh_sim::Resources::estimate)), plus the process's resident set
//! before the workload (the program itself and its started thread pool, which the estimate
//! does not count), must lie within a factor of 2 of that peak.
//!
//! `cargo test -p sosh-sim --test memory_estimate -- --nocapture` prints the table.

use sosh_sim::{Resources, Validate};
use std::process::Command;

use sosh_config::workload_toml;
use sosh_sim::{ExperimentConfig, record_trajectory, run_all};
use sosh_study::summarize;

/// The variable that makes this binary a child running one workload.
const CHILD: &str = "SOSH_MEMORY_CHILD";

fn paper(trajectories: bool) -> String {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/paper.toml");
    let text = std::fs::read_to_string(path).expect("configs/paper.toml");
    if trajectories {
        text
    } else {
        text.replace("[trajectories]\nstride = 1\ntrials = [0]\n", "")
    }
}

fn ring(n: usize) -> String {
    format!("kind = \"circulant\"\nn = {n}\nk = 5")
}

const PIPELINE: &str = "[detection]\npredictor = \"nominal\"\nkappa = 3.0\nthresholds = \"inline\"\n\
    calibration_trials = 1\nwarm_up = 5\n[[method]]\nkind = \"sosh\"\nhallucination = \"nominal\"\n";

/// The workloads: the paper's experiment with and without its trajectories, and one trial
/// on ring lattices (degree 10) of each kind of trial loop. Steps are few: the peak does not
/// grow with the horizon, and the test runs in the debug profile.
fn workload(name: &str) -> String {
    match name {
        "paper" => paper(false),
        "paper_trajectories" => paper(true),
        "ring1e5_none" => workload_toml(&ring(100_000), 20, 1, "[[method]]\nkind = \"none\"\n"),
        "ring1e6_none" => workload_toml(&ring(1_000_000), 2, 1, "[[method]]\nkind = \"none\"\n"),
        "ring1e5_wmsr" => workload_toml(
            &ring(100_000),
            10,
            1,
            "[[method]]\nkind = \"wmsr\"\nf = 1\nvariant = \"standard\"\n",
        ),
        "ring2e4_pipeline" => workload_toml(&ring(20_000), 12, 1, PIPELINE),
        // Lossy, delayed links: the messages in flight over `delay_max + 1` steps.
        "ring1e5_delayed" => workload_toml(&ring(100_000), 12, 1, "[[method]]\nkind = \"none\"\n")
            .replace(
                "[graph]",
                "[network]\nloss = 0.1\ndelay = 2\ndelay_max = 6\n[graph]",
            ),
        other => panic!("no workload {other}"),
    }
}

/// The workloads checked; the 10⁶-agent ring only in an optimised build (its graph takes
/// seconds to build in the debug profile).
fn workloads() -> Vec<&'static str> {
    let mut w = vec![
        "paper",
        "paper_trajectories",
        "ring1e5_none",
        "ring1e5_wmsr",
        "ring2e4_pipeline",
        "ring1e5_delayed",
    ];
    if !cfg!(debug_assertions) {
        w.push("ring1e6_none");
    }
    w
}

/// A `kB` field of `/proc/self/status`, in bytes.
fn status_bytes(key: &str) -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").expect("/proc/self/status");
    status
        .lines()
        .find_map(|l| l.strip_prefix(key))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse::<f64>().ok())
        .map(|kb| kb * 1024.0)
        .unwrap_or_else(|| panic!("{key} in /proc/self/status"))
}

/// The child: runs the workload named by [`CHILD`] and prints `MEMORY <program bytes>
/// <peak bytes> <estimate bytes>`. Without the variable it does nothing.
#[test]
fn child_process_of_the_memory_test() {
    let Ok(name) = std::env::var(CHILD) else {
        return;
    };
    // The program: its code and the default pool's threads, each started with its stack and
    // allocator arena (on a many-core machine these are megabytes the estimate leaves out).
    rayon::broadcast(|_| std::hint::black_box(vec![0u8; 64]));
    let program = status_bytes("VmRSS:");
    let config = ExperimentConfig::from_toml_str(&workload(&name)).expect("workload config");
    let estimate = config.estimate().memory_bytes;
    let exp = config
        .validate()
        .and_then(|e| e.calibrate())
        .expect("workload validates");
    let outcomes = run_all(&exp, &|| {});
    let summary = summarize(&exp, &outcomes);
    let trajectories: Vec<_> = exp
        .trajectories
        .as_ref()
        .map(|t| {
            (0..exp.methods.len())
                .flat_map(|m| t.trials.iter().map(move |&trial| (m, trial)))
                .map(|(m, trial)| record_trajectory(&exp, m, trial, t.stride))
                .collect()
        })
        .unwrap_or_default();
    std::hint::black_box((&outcomes, &summary, &trajectories));
    let peak = status_bytes("VmHWM:");
    println!("MEMORY {program} {peak} {estimate}");
}

#[test]
fn the_memory_estimate_is_within_twice_the_measured_peak() {
    if std::env::var(CHILD).is_ok() {
        return;
    }
    let exe = std::env::current_exe().expect("test binary");
    let mb = |b: f64| b / 1e6;
    // Every child at once: each measures only its own peak.
    let children: Vec<_> = workloads()
        .into_iter()
        .map(|name| {
            let child = Command::new(&exe)
                .args(["--exact", "child_process_of_the_memory_test", "--nocapture"])
                .args(["--test-threads", "1"])
                .env(CHILD, name)
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .expect("child process");
            (name, child)
        })
        .collect();
    let mut rows = Vec::new();
    for (name, child) in children {
        let out = child.wait_with_output().expect("child process");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{name}: {text}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: Vec<f64> = text
            .lines()
            .find_map(|l| l.split_once("MEMORY ").map(|(_, v)| v))
            .unwrap_or_else(|| panic!("{name}: no MEMORY line in {text}"))
            .split_whitespace()
            .map(|x| x.parse().expect("a number"))
            .collect();
        let (program, peak, estimate) = (v[0], v[1], v[2]);
        let ratio = (program + estimate) / peak;
        println!(
            "| {name} | {:.1} | {:.1} | {:.1} | {:.2} |",
            mb(program),
            mb(estimate),
            mb(peak),
            ratio
        );
        rows.push((name, program, peak, estimate, ratio));
    }
    for (name, program, peak, estimate, ratio) in rows {
        assert!(
            (0.5..=2.0).contains(&ratio),
            "{name}: program {:.1} MB + estimate {:.1} MB against a peak of {:.1} MB (ratio {ratio:.2})",
            mb(program),
            mb(estimate),
            mb(peak)
        );
    }
}
