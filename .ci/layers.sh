#!/usr/bin/env bash
# The crate layering of docs/architecture.md, checked on the resolved dependency graph:
# each crate's direct sosh-* dependencies stay within the layers below it, the numeric crates
# pull in no serialization, and the output stack (polars, plotters, gif) enters the build in
# sosh-report and nowhere below. Prints what breaks a rule and exits 1.
set -euo pipefail
cd "$(dirname "$0")/.."

fail=0
direct() { cargo tree -p "$1" -e normal --depth 1 --prefix none --offline 2>/dev/null | tail -n +2 | grep -oE '^sosh[a-z-]*' | sort -u || true; }
everything() { cargo tree -p "$1" -e normal --prefix none --offline 2>/dev/null | awk '{print $1}' | sort -u; }

# crate: the sosh-* crates it may depend on directly.
declare -A allowed=(
  [sosh-graph]=""
  [sosh-detect]="sosh-graph"
  [sosh-mitigate]="sosh-graph sosh-detect"
  [sosh-stability]="sosh-graph"
  [sosh-config]="sosh-graph sosh-detect sosh-mitigate"
  [sosh-sim]="sosh-graph sosh-detect sosh-mitigate sosh-stability sosh-config"
  [sosh-study]="sosh-detect sosh-config sosh-sim sosh-stability"
  [sosh-report]="sosh-graph sosh-detect sosh-mitigate sosh-config sosh-study"
  [sosh]="sosh-graph sosh-detect sosh-mitigate sosh-stability sosh-sim sosh-config sosh-study sosh-report"
  [sosh-python]="sosh sosh-graph sosh-mitigate sosh-sim sosh-config sosh-study sosh-report"
)
for crate in "${!allowed[@]}"; do
  for dep in $(direct "$crate"); do
    if [[ " ${allowed[$crate]} " != *" $dep "* ]]; then
      echo "layering: $crate depends on $dep" >&2
      fail=1
    fi
  done
done
for crate in sosh-graph sosh-detect sosh-mitigate sosh-stability; do
  for dep in $(everything "$crate" | grep -xE 'serde|toml|serde_json|polars|plotters|gif|clap|anyhow' || true); do
    echo "layering: numeric crate $crate pulls in $dep" >&2
    fail=1
  done
done
for crate in sosh-sim sosh-config sosh-study; do
  for dep in $(everything "$crate" | grep -xE 'polars|plotters|gif|clap|anyhow' || true); do
    echo "layering: $crate pulls in $dep" >&2
    fail=1
  done
done
# Serialization is the text side's: serde and TOML are direct dependencies of sosh-config
# and of the binaries (the CLI, xtask, the Python module) only; any other crate that takes
# them on fails.
direct_all() { cargo tree -p "$1" -e normal --depth 1 --prefix none --offline 2>/dev/null | tail -n +2 | awk '{print $1}' | sort -u || true; }
for crate in sosh-graph sosh-detect sosh-mitigate sosh-stability sosh-sim sosh-study sosh-report; do
  for dep in $(direct_all "$crate" | grep -xE 'serde|serde_json|serde_path_to_error|toml|schemars' || true); do
    echo "layering: $crate depends on $dep directly (serialization belongs to sosh-config)" >&2
    fail=1
  done
done
# sosh-report writes what sosh-study computed: it depends on the engine only for its tests,
# and no source of it outside tests (and the unit tests of trajectory.rs) calls a function
# that runs or summarises trials.
if grep -rnE 'RunResults::run|run_trials\(|summarize_point\(|DetectionStudy::run|\.calibrate\(\)|run_all\(|record_trajectory\(|simulate\(' crates/report/src --include=*.rs \
  | grep -vE '/tests\.rs:|/tests/|^[^:]*:[0-9]+:\s*//' \
  | grep -vE 'crates/report/src/trajectory\.rs:.*record_trajectory'; then
  echo "layering: sosh-report runs trials (above)" >&2
  fail=1
fi
exit $fail
