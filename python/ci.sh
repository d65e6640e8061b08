#!/usr/bin/env bash
# CI of the Python package: a fresh virtual environment, the wheel built and installed with
# `pip install ./python` (maturin), the pytest suite (which compares with the `sosh` binary
# and the Rust custom_method example) and the three examples. The wheel's build shares the
# workspace's target/ (CARGO_TARGET_DIR), so a warm target/ is reused.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"

scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
python3 -m venv "$scratch/venv"
py="$scratch/venv/bin/python"
"$py" -m pip install --quiet --upgrade pip
"$py" -m pip install --quiet -r python/requirements-dev.txt

# What the tests compare with: the command line and the Rust median filter example.
cargo build --release --quiet -p sosh --bin sosh --example custom_method
export SOSH_BIN="$CARGO_TARGET_DIR/release/sosh"

start=$(date +%s)
"$py" -m pip install --quiet ./python
echo "python/ci.sh: wheel built and installed in $(( $(date +%s) - start )) s"

# From the repository's root, so that `import sosh` is the installed package.
"$scratch/venv/bin/pytest" python/tests -q -p no:cacheprovider

"$py" python/examples/quickstart.py "$scratch/paths.png" > "$scratch/quickstart.out"
grep -q '^| none | V100' "$scratch/quickstart.out"
test -s "$scratch/paths.png"
"$py" python/examples/custom_rule.py "$scratch/custom" > "$scratch/custom_rule.out"
grep -q '^| median | V100' "$scratch/custom_rule.out"
test -f "$scratch/custom/summary.parquet"
"$py" python/examples/networkx_sweep.py "$scratch/nx" > "$scratch/networkx_sweep.out"
test -s "$scratch/nx/vinf_vs_bias.png"
test -f "$scratch/nx/sweep/summary.parquet"
echo "python/ci.sh: all checks passed"
