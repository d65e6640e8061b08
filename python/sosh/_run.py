"""Runs: every method on every trial in Rust, with the GIL released, and their results as the
DataFrames ``sosh run`` writes as parquet files."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any, List, Optional, Union

import polars as pl

from . import _sosh
from ._experiment import Experiment, PathLike
from ._frames import frame, to_backend
from ._progress import Progress

__all__ = ["RunResult", "run", "reproduce"]


class RunResult:
    """The outcome of :func:`sosh.run`: the tables of ``sosh run``'s output folder as
    DataFrames, Table I as Markdown, and the folder itself through :meth:`write`.

    ``curves``, ``trials``, ``summary``, ``trajectories`` and ``detection`` have the columns
    and values of ``curves.parquet``, ``trials.parquet``, ``summary.parquet``,
    ``trajectories.parquet`` and ``detection.parquet`` (NaN and infinities are null, as
    there). They are polars DataFrames, or pandas ones for ``backend="pandas"``; every polars
    DataFrame also has ``.to_pandas()``.
    """

    def __init__(self, native: "_sosh.Run", backend: str, quiet: bool) -> None:
        self._native = native
        self._backend = backend
        self._quiet = quiet
        self._cache: dict = {}

    def _table(self, name: str) -> Any:
        if name not in self._cache:
            cols = getattr(self._native, name)()
            self._cache[name] = None if cols is None else frame(cols)
        df = self._cache[name]
        return None if df is None else to_backend(df, self._backend)

    @property
    def curves(self) -> Any:
        """``method, trial, k, V``: the formation error of every trial at every step."""
        return self._table("curves")

    @property
    def trials(self) -> Any:
        """``method, trial, diverged, diverged_at, V100, Vinf, AUC, T1`` per trial."""
        return self._table("trials")

    @property
    def summary(self) -> Any:
        """Per method and metric: the trial-mean value with its Monte Carlo interval, the
        spread over trials, the paper's value and verdict where compared, the survivors."""
        return self._table("summary")

    @property
    def trajectories(self) -> Any:
        """Per (method, trial, k, agent, neighbor): true states, broadcasts as received and
        the values used in their place; ``None`` unless run with ``trajectories=True``."""
        return self._table("trajectories")

    @property
    def detection(self) -> Any:
        """One row per scenario and method of the detection study (``detection.parquet``);
        ``None`` for an experiment without ``[detection]``. Computed on first access (the
        study runs its own scenarios), through the files ``sosh run`` writes."""
        if "detection" not in self._cache:
            with tempfile.TemporaryDirectory(prefix="sosh-detection-") as tmp:
                has = self._native.detection(tmp)
                self._cache["detection"] = (
                    pl.read_parquet(os.path.join(tmp, "detection.parquet")) if has else None
                )
        df = self._cache["detection"]
        return None if df is None else to_backend(df, self._backend)

    @property
    def methods(self) -> List[str]:
        """Method names in table order."""
        return list(self._native.method_names())

    @property
    def config_toml(self) -> str:
        """The resolved config (``config.toml`` of the output folder)."""
        return self._native.config_toml()

    @property
    def warnings(self) -> List[str]:
        """What validation warned about."""
        return list(self._native.warnings())

    def table(self) -> str:
        """Table I as Markdown (``table.md``): trial means with their Monte Carlo spread and,
        where compared, the paper's values and a verdict per cell."""
        return self._native.table()

    def write(self, dir: PathLike, *, force: bool = False) -> List[Path]:
        """Writes the output folder ``sosh run`` writes (parquet tables, ``table.md``,
        figures, the animation when trajectories were recorded, ``config.toml``,
        ``run.json``, the manifest) into ``dir``, with the command line's rules: staged, so
        nothing of it appears unless complete (Ctrl-C included); a folder holding files sosh
        did not write is refused unless ``force`` (they are kept). Returns the files."""
        return [Path(p) for p in self._native.write(os.fspath(dir), force)]

    def __repr__(self) -> str:
        return f"sosh.RunResult(methods={self.methods})"


def _experiment(exp_or_path: Union[Experiment, PathLike]) -> Experiment:
    if isinstance(exp_or_path, Experiment):
        return exp_or_path
    if isinstance(exp_or_path, (str, os.PathLike)):
        return Experiment.load(exp_or_path)
    raise TypeError(f"expected a sosh.Experiment or a path, got {type(exp_or_path).__name__}")


def _run(exp: Experiment, *, trials: Optional[int], seed: Optional[int], trajectories: bool,
         threads: Optional[int], quiet: bool, backend: str,
         paper_table: Optional[str]) -> RunResult:
    if backend not in ("polars", "pandas"):
        raise ValueError(f"backend must be 'polars' or 'pandas', got {backend!r}")
    if threads is not None and threads < 1:
        raise ValueError(f"threads must be >= 1, got {threads}")
    total = len(exp.methods) * (trials if trials is not None else exp.trials)
    progress = Progress(f"{exp.name}", total, quiet)
    rules = [(r.method_name(), bool(r.oracle), r) for r in exp.rules]
    try:
        native = _sosh.run(exp._config, rules, trials=trials, seed=seed,
                           trajectories=trajectories, threads=threads,
                           progress=None if quiet else progress.update,
                           paper_table=paper_table)
    finally:
        progress.close()
    return RunResult(native, backend, quiet)


def run(exp_or_path: Union[Experiment, PathLike], *, trials: Optional[int] = None,
        seed: Optional[int] = None, trajectories: bool = False, threads: Optional[int] = None,
        quiet: bool = False, backend: str = "polars",
        paper_table: Optional[PathLike] = None) -> RunResult:
    """Runs every method of an experiment (a :class:`sosh.Experiment` or a config file) on
    every trial, as ``sosh run`` does, and returns its tables.

    ``trials`` and ``seed`` override the config's (``--trials``, ``--seed``).
    ``trajectories=True`` records the config's ``[trajectories]`` (trial 0 at every step when
    it has none); ``False`` drops them, as ``--no-trajectories``. ``threads`` sizes the thread
    pool (default: all cores); results are the same bits for any count. Progress is shown
    (tqdm when installed) unless ``quiet``. ``paper_table`` compares with a reference table in
    the format of ``configs/table1.toml`` (``--paper-table``).

    The GIL is released while Rust runs; methods written in Python take it for their calls.
    Ctrl-C raises ``KeyboardInterrupt`` within a tenth of a second of the running trials'
    next step (built-in methods: their next trial), and nothing is kept.
    """
    exp = _experiment(exp_or_path)
    paper = None if paper_table is None else os.fspath(paper_table)
    return _run(exp, trials=trials, seed=seed, trajectories=trajectories, threads=threads,
                quiet=quiet, backend=backend, paper_table=paper)


def reproduce(*, out: Optional[PathLike] = None, trials: Optional[int] = None,
              seed: Optional[int] = None, trajectories: bool = True,
              threads: Optional[int] = None, quiet: bool = False, backend: str = "polars",
              force: bool = False) -> RunResult:
    """The paper's experiment (``configs/paper.toml``, compiled in) beside the paper's
    Table I, as ``sosh reproduce``: ``reproduce().table()`` is Table I. With ``out``, also
    writes the output folder there (:meth:`RunResult.write`)."""
    result = _run(Experiment.paper(), trials=trials, seed=seed, trajectories=trajectories,
                  threads=threads, quiet=quiet, backend=backend, paper_table="builtin")
    if out is not None:
        result.write(out, force=force)
    return result
