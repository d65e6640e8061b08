"""The command line's other commands, run in-process: ``sweep``, ``merge``, ``calibrate`` and
``stability``. Their logic lives in the command line's library (``sosh_cli``), so they are
called with the same arguments as ``sosh``, write into an output folder you name (staged, as
on the command line), and the tables are read back from there."""

from __future__ import annotations

import contextlib
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any, Dict, Iterator, List, Mapping, Optional, Union

import polars as pl

from . import _sosh
from ._experiment import Experiment, PathLike
from ._frames import to_backend

__all__ = ["Output", "sweep", "merge", "stability", "calibrate"]


class Output:
    """An output folder the command line wrote, with its tables read back.

    ``out["summary"]`` (or ``out.summary``) is ``summary.parquet`` as a DataFrame, for every
    parquet file of the folder; :meth:`markdown` reads its Markdown files (``summary.md``,
    ``boundaries.md``).
    """

    def __init__(self, path: PathLike, backend: str = "polars") -> None:
        #: The folder.
        self.path = Path(path)
        self._backend = backend
        self._tables: Dict[str, pl.DataFrame] = {}

    @property
    def files(self) -> List[str]:
        """The names of the folder's files."""
        return sorted(p.name for p in self.path.iterdir() if p.is_file())

    @property
    def tables(self) -> List[str]:
        """The names of its parquet tables (without ``.parquet``)."""
        return [f[: -len(".parquet")] for f in self.files if f.endswith(".parquet")]

    def __getitem__(self, name: str) -> Any:
        if name not in self._tables:
            path = self.path / f"{name}.parquet"
            if not path.is_file():
                raise KeyError(f"{name}: no {path.name} in {self.path} (tables: {self.tables})")
            self._tables[name] = pl.read_parquet(path)
        return to_backend(self._tables[name], self._backend)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        try:
            return self[name]
        except KeyError as e:
            raise AttributeError(str(e)) from None

    def markdown(self, name: str) -> str:
        """The text of ``name`` (``summary.md`` or ``summary``)."""
        if not name.endswith(".md"):
            name += ".md"
        return (self.path / name).read_text()

    def __repr__(self) -> str:
        return f"sosh.Output({str(self.path)!r}, tables={self.tables})"


def _cli(args: List[str]) -> None:
    sys.stdout.flush()
    _sosh.cli(args)


@contextlib.contextmanager
def _stdout_to(path: str) -> Iterator[None]:
    """File descriptor 1 redirected to ``path`` (the commands print their JSON there)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(path, "wb") as f:
            os.dup2(f.fileno(), 1)
            try:
                yield
            finally:
                os.dup2(saved, 1)
    finally:
        os.close(saved)


def _json_of(args: List[str]) -> Any:
    with tempfile.TemporaryDirectory(prefix="sosh-json-") as tmp:
        out = os.path.join(tmp, "stdout.json")
        with _stdout_to(out):
            _cli(args)
        with open(out) as f:
            return json.load(f)


def _sweep_file(spec: Union[PathLike, Mapping[str, Any]], base: Optional[Experiment],
                tmp: str) -> str:
    if isinstance(spec, Mapping):
        d = dict(spec)
        if base is not None:
            base_path = os.path.join(tmp, "base.toml")
            with open(base_path, "w") as f:
                f.write(base.to_toml())
            d["base"] = "base.toml"
        # The sweep is named after its file: after the base experiment when there is one.
        stem = f"{base.name}_sweep" if base is not None else "sweep"
        path = os.path.join(tmp, f"{stem}.toml")
        with open(path, "w") as f:
            f.write(_sosh.dumps_toml(d))
        return path
    if base is not None:
        raise ValueError("base= goes with a sweep given as a dict (a sweep file names its base)")
    return os.fspath(spec)


def sweep(spec: Union[PathLike, Mapping[str, Any]], *, base: Optional[Experiment] = None,
          out: Optional[PathLike] = None, shard: Optional[str] = None, force: bool = False,
          quiet: bool = False, backend: str = "polars") -> Output:
    """Runs a sweep, as ``sosh sweep``: a sweep file (``configs/sweep_*.toml``), or the same
    as a dict with ``base`` an :class:`sosh.Experiment` (methods written in Python cannot be
    swept: the sweep builds its points from the config).

    Writes into ``out`` (default: a new temporary folder) and returns it as an
    :class:`sosh.Output` (``summary``, ``trials``, ``sweep`` … as DataFrames). ``shard="I/N"``
    runs one slice of the work into a shard folder for :func:`sosh.merge`.

    Ctrl-C: the command has no stop hook, so it is honoured when the sweep returns (its
    complete folder is then in place and ``KeyboardInterrupt`` says so).
    """
    if out is None:
        out = tempfile.mkdtemp(prefix="sosh-sweep-")
        force = True
    with tempfile.TemporaryDirectory(prefix="sosh-sweepfile-") as tmp:
        args = ["sweep", _sweep_file(spec, base, tmp), "--out", os.fspath(out)]
        if shard is not None:
            args += ["--shard", shard]
        if force:
            args.append("--force")
        if quiet:
            args.append("--quiet")
        with _stdout_to(os.devnull):
            _cli(args)
    return Output(out, backend)


def merge(*shards: PathLike, out: PathLike, force: bool = False, quiet: bool = False,
          backend: str = "polars") -> Output:
    """Merges the shard folders of a sweep run with ``shard="I/N"`` into the unsharded
    outputs, bit for bit, as ``sosh merge``; returns the merged folder."""
    if not shards:
        raise ValueError("merge needs at least one shard folder")
    args = ["merge", "--out", os.fspath(out)] + [os.fspath(s) for s in shards]
    if force:
        args.append("--force")
    if quiet:
        args.append("--quiet")
    with _stdout_to(os.devnull):
        _cli(args)
    return Output(out, backend)


def stability(config: Union[Experiment, PathLike], *, gamma: Optional[float] = None,
              m: Optional[float] = None, dt: Optional[float] = None,
              alpha: Optional[float] = None) -> Dict[str, Any]:
    """The Lyapunov certificate and the linearised boundaries of a config, as
    ``sosh stability CONFIG --json``: the report as a dict."""
    with tempfile.TemporaryDirectory(prefix="sosh-stability-") as tmp:
        path = _config_file(config, tmp)
        args = ["stability", path, "--json"]
        for flag, v in (("--gamma", gamma), ("--m", m), ("--dt", dt), ("--alpha", alpha)):
            if v is not None:
                args += [flag, repr(float(v))]
        return _json_of(args)


def calibrate(config: Union[Experiment, PathLike], *, out: PathLike,
              trials: Optional[int] = None, kappa: Optional[float] = None) -> Dict[str, Any]:
    """Calibrates residual thresholds from attack-free runs of a config with ``[detection]``,
    as ``sosh calibrate CONFIG --out FILE --json``: writes the thresholds file ``out`` and
    returns the summary as a dict."""
    with tempfile.TemporaryDirectory(prefix="sosh-calibrate-") as tmp:
        path = _config_file(config, tmp)
        args = ["calibrate", path, "--out", os.fspath(out), "--json"]
        if trials is not None:
            args += ["--trials", str(int(trials))]
        if kappa is not None:
            args += ["--kappa", repr(float(kappa))]
        return _json_of(args)


def _config_file(config: Union[Experiment, PathLike], tmp: str) -> str:
    if isinstance(config, Experiment):
        if config.path is not None and os.path.isfile(config.path):
            return config.path
        path = os.path.join(tmp, f"{config.name}.toml")
        with open(path, "w") as f:
            f.write(config.to_toml())
        return path
    return os.fspath(config)
