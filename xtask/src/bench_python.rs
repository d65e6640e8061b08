//! The Python package's row of `cargo xtask bench`: a NumPy median rule run by sosh against
//! the NumPy loop of the same method alone (`python/bench.py --rule-only`), when `python3`
//! can import the installed `sosh` package.

use std::process::Command;

use anyhow::{Context, Result, bail};

/// Prints the rule row, or a note saying why it is skipped.
pub fn run(quick: bool, no_peer: bool) -> Result<()> {
    if no_peer {
        return Ok(());
    }
    sosh_cli::say!(
        "\n## A method written in Python: NumPy median rule, ring n = 10⁴ (degree 10), sosh against the NumPy loop alone\n"
    );
    let importable = Command::new("python3")
        .args(["-c", "import sosh, numpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !importable {
        sosh_cli::say!(
            "note: skipped (needs the Python package in python3: `pip install ./python`)"
        );
        return Ok(());
    }
    let (runs, steps) = if quick { ("1", "50") } else { ("5", "200") };
    let out = Command::new("python3")
        .args([
            "python/bench.py",
            "--rule-only",
            "--runs",
            runs,
            "--steps",
            steps,
        ])
        .output()
        .context("running python/bench.py")?;
    if !out.status.success() {
        bail!(
            "python/bench.py failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let line = String::from_utf8_lossy(&out.stdout);
    let v: serde_json::Value =
        serde_json::from_str(line.trim()).context("python/bench.py output")?;
    let num = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    sosh_cli::say!(
        "| {steps} steps, median of {runs} alternating pairs | wall [s] | ratio (NumPy / sosh) |\n|---|---|---|"
    );
    sosh_cli::say!(
        "| sosh with the rule (`sosh.run`) | {:.3} | |",
        num("sosh_s")
    );
    sosh_cli::say!(
        "| NumPy loop of the same method | {:.3} | {:.2} (pairs {:.2}–{:.2}) |",
        num("numpy_s"),
        num("ratio"),
        num("ratio_min"),
        num("ratio_max")
    );
    Ok(())
}
