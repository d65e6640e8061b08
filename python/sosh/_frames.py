"""Tables from the native module as DataFrames: whole NumPy arrays per column, assembled
into polars Series (pandas through polars)."""

from __future__ import annotations

from typing import Any

import numpy as np
import polars as pl

_DTYPES = {"u32": pl.UInt32, "f64": pl.Float64, "bool": pl.Boolean}


def _series(name: str, kind: str, values: np.ndarray, valid: Any, categories: Any) -> pl.Series:
    if kind == "str":
        s = pl.Series(name, categories, dtype=pl.String).gather(values.astype(np.int64))
    else:
        s = pl.Series(name, values, dtype=_DTYPES[kind])
    if valid is not None:
        frame = pl.DataFrame({"v": s, "ok": pl.Series(valid, dtype=pl.Boolean)})
        s = frame.select(pl.when(pl.col("ok")).then(pl.col("v")).alias(name)).to_series()
    return s.alias(name)


def frame(columns: list, backend: str = "polars") -> Any:
    """A DataFrame of ``columns`` (name, kind, values, valid, categories) in ``backend``."""
    df = pl.DataFrame([_series(*c) for c in columns])
    return to_backend(df, backend)


def to_backend(df: pl.DataFrame, backend: str) -> Any:
    """``df`` as polars, or as pandas for ``backend="pandas"``."""
    if backend == "polars":
        return df
    if backend == "pandas":
        return df.to_pandas()
    raise ValueError(f"backend must be 'polars' or 'pandas', got {backend!r}")
