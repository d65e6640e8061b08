"""sosh from Python: adversarially robust formation control experiments, run by the Rust
simulator, with results as DataFrames and methods written in NumPy.

::

    import sosh
    result = sosh.reproduce()           # the paper's experiment, 7 methods x 30 trials
    print(result.table())               # Table I beside the paper's
    result.summary                      # summary.parquet as a polars DataFrame

See ``docs/python.md`` in the repository for a walk-through and the API reference.
"""

from __future__ import annotations

from . import _sosh, graph
from ._cli import Output, calibrate, merge, stability, sweep
from ._errors import ConfigError, UsageError
from ._experiment import Experiment, load
from ._rules import OracleRule, Rule, RuleContext, Step, Truth, rule
from ._run import RunResult, reproduce, run

#: The version of sosh this package was built from.
__version__: str = _sosh.__version__

__all__ = [
    "ConfigError",
    "Experiment",
    "OracleRule",
    "Output",
    "Rule",
    "RuleContext",
    "RunResult",
    "Step",
    "Truth",
    "UsageError",
    "calibrate",
    "graph",
    "load",
    "merge",
    "reproduce",
    "rule",
    "run",
    "stability",
    "sweep",
]
