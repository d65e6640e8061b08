"""Results from Python are the command line's, value for value: the same config run by
`sosh run` and by `sosh.run` gives equal tables, and `RunResult.write` the same files."""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest

import sosh


def assert_same(df: pl.DataFrame, path) -> None:
    """`df` equals the parquet file: columns, dtypes, nulls and every value (floats to the
    bit: the values are the same computation)."""
    ref = pl.read_parquet(path)
    assert df.columns == ref.columns, (df.columns, ref.columns)
    assert df.dtypes == ref.dtypes, (df.dtypes, ref.dtypes)
    assert df.height == ref.height
    for name in df.columns:
        a, b = df[name], ref[name]
        assert a.is_null().to_list() == b.is_null().to_list(), name
        if a.dtype == pl.Float64:
            x = a.fill_null(0.0).to_numpy()
            y = b.fill_null(0.0).to_numpy()
            assert np.array_equal(x.view(np.uint64), y.view(np.uint64)), name
        else:
            assert a.equals(b), name


@pytest.fixture(scope="module")
def paper_cli(cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "paper"
    cli("run", "configs/paper.toml", "--out", out, "--trials", "6")
    return out


@pytest.fixture(scope="module")
def paper_py(root):
    return sosh.run(root / "configs/paper.toml", trials=6, trajectories=True, quiet=True)


@pytest.mark.parametrize("table", ["curves", "trials", "summary", "trajectories"])
def test_tables_equal_the_cli_parquet_files(paper_cli, paper_py, table):
    assert_same(getattr(paper_py, table), paper_cli / f"{table}.parquet")


def test_table_md_equals_the_cli_one(paper_cli, paper_py):
    assert paper_py.table() == (paper_cli / "table.md").read_text()


def test_reproduce_is_the_committed_table_one(root):
    result = sosh.reproduce(trajectories=False, quiet=True)
    assert result.table() == (root / "results/paper/table.md").read_text()
    assert_same(result.summary, root / "results/paper/summary.parquet")
    assert_same(result.curves, root / "results/paper/curves.parquet")


def test_write_gives_the_cli_files_byte_for_byte(paper_cli, paper_py, tmp_path):
    out = tmp_path / "py"
    files = paper_py.write(out)
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(p.name for p in paper_cli.iterdir())
    assert sorted(p.name for p in files) == names
    # Everything but run.json (command line, timings) and the manifest (which checksums
    # run.json) is the same bytes.
    for name in names:
        if name in ("run.json", "sosh-manifest.json"):
            continue
        assert (out / name).read_bytes() == (paper_cli / name).read_bytes(), name


def test_pandas_backend_has_the_same_values(paper_py, root):
    pdf = sosh.run(root / "configs/paper.toml", trials=6, quiet=True, backend="pandas").trials
    assert list(pdf.columns) == paper_py.trials.columns
    assert np.array_equal(pdf["AUC"].to_numpy(), paper_py.trials["AUC"].to_numpy())
    assert paper_py.curves.to_pandas().shape == (paper_py.curves.height, 4)


def test_seed_and_threads_do_not_change_bits_but_seed_does_change_draws(root):
    a = sosh.run(root / "configs/paper.toml", trials=4, threads=1, quiet=True).curves
    b = sosh.run(root / "configs/paper.toml", trials=4, threads=2, quiet=True).curves
    assert a.equals(b)
    c = sosh.run(root / "configs/paper.toml", trials=4, seed=7, quiet=True).curves
    assert not a.equals(c)


def test_detection_table_equals_the_cli_one(cli, tmp_path, root):
    d = sosh.load(root / "configs/detect.toml").to_dict()
    d["trials"] = 4
    d["detection"]["calibration_trials"] = 20
    d["detection"]["scenario"] = d["detection"]["scenario"][:2]
    small = sosh.Experiment.from_dict(d)
    config = tmp_path / "detect_small.toml"
    config.write_text(small.to_toml())
    out = tmp_path / "cli"
    cli("run", config, "--out", out)
    result = sosh.run(config, quiet=True)
    assert_same(result.detection, out / "detection.parquet")
    assert_same(result.trials, out / "trials.parquet")
    assert sosh.run(root / "configs/paper.toml", trials=2, quiet=True).detection is None
