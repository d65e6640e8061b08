"""Experiments: a config of the TOML schema (from a file, TOML text or a dict) and the methods
written in Python that run beside its built-in ones."""

from __future__ import annotations

import os
from typing import Any, Dict, Iterable, Mapping, Optional, Tuple, Union

from . import _sosh
from ._rules import Rule

__all__ = ["Experiment", "load"]

PathLike = Union[str, "os.PathLike[str]"]


class Experiment:
    """An experiment config (the schema of ``configs/*.toml``), checked when it is made, and
    the :class:`sosh.Rule` methods that run after its built-in ones.

    Make one with :func:`sosh.load`, :meth:`from_toml`, :meth:`from_dict` or :meth:`paper`;
    every value is checked as for a TOML file, and a bad one raises
    :class:`sosh.ConfigError` naming its key. Experiments are immutable: :meth:`replace` and
    :meth:`with_rules` return new ones.
    """

    __slots__ = ("_config", "_rules")

    def __init__(self, config: "_sosh.Config", rules: Iterable[Rule] = ()) -> None:
        self._config = config
        self._rules: Tuple[Rule, ...] = tuple(rules)
        for r in self._rules:
            if not isinstance(r, Rule):
                raise TypeError(f"rules must be sosh.Rule objects, got {type(r).__name__}")

    @classmethod
    def from_toml(cls, text: str) -> "Experiment":
        """An experiment from TOML text (the schema of ``configs/*.toml``)."""
        return cls(_sosh.Config.from_toml(text))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Experiment":
        """An experiment from a dict of the TOML schema (``{"graph": {"kind": "complete",
        "n": 5}, ...}``); NumPy arrays stand for lists (initial states, positions)."""
        return cls(_sosh.Config.from_dict(dict(d)))

    @classmethod
    def load(cls, path: PathLike) -> "Experiment":
        """An experiment from a TOML file; paths inside it are relative to the file."""
        return cls(_sosh.Config.load(os.fspath(path)))

    @classmethod
    def paper(cls) -> "Experiment":
        """The paper's experiment (``configs/paper.toml``, compiled in)."""
        return cls(_sosh.Config.paper())

    def to_dict(self) -> Dict[str, Any]:
        """The config as a dict of plain values (every default filled in)."""
        return self._config.to_dict()

    def to_toml(self) -> str:
        """The config as TOML text; :meth:`from_toml` reads it back."""
        return self._config.to_toml()

    def replace(self, **changes: Any) -> "Experiment":
        """A copy with top-level keys replaced, checked again; the rules are kept.

        ``exp.replace(trials=5, graph=sosh.graph.from_networkx(G))``. Nested tables are
        replaced whole (``attack={...}``); ``None`` removes a key (``trajectories=None``,
        ``attack=None`` for an attack-free run), and ``method=[]`` leaves only the rules.
        """
        d = self.to_dict()
        for key, value in changes.items():
            if value is None:
                d.pop(key, None)
            else:
                d[key] = value
        return Experiment(_sosh.Config.from_dict(d), self._rules)

    def with_rules(self, *rules: Rule) -> "Experiment":
        """A copy with ``rules`` (methods written in Python) added after the others."""
        return Experiment(self._config, self._rules + tuple(rules))

    @property
    def rules(self) -> Tuple[Rule, ...]:
        """The methods written in Python, in table order after the built-in ones."""
        return self._rules

    @property
    def name(self) -> str:
        """The experiment's name (used in file names and figure titles)."""
        return str(self.to_dict()["name"])

    @property
    def trials(self) -> int:
        """Monte Carlo trials."""
        return int(self.to_dict()["trials"])

    @property
    def seed(self) -> int:
        """Master seed."""
        return int(self.to_dict()["seed"])

    @property
    def methods(self) -> list:
        """Method names in table order: the config's, then the rules'."""
        return list(self._config.method_names()) + [r.method_name() for r in self._rules]

    @property
    def path(self) -> Optional[str]:
        """The file the config was read from, if any."""
        p = self._config.path
        return None if p is None else str(p)

    @property
    def warnings(self) -> list:
        """What validation warns about (e.g. a graph that is not connected)."""
        return list(self._config.warnings())

    def __repr__(self) -> str:
        return (f"sosh.Experiment(name={self.name!r}, trials={self.trials}, "
                f"methods={self.methods})")


def _builtin_name(m: Mapping[str, Any], kind: str) -> str:
    if kind == "wmsr":
        return f"wmsr_{m.get('variant', 'standard')}"
    if kind == "sosh":
        return f"sosh_{m.get('hallucination', 'taylor2')}"
    return kind


def load(path: PathLike) -> Experiment:
    """Reads an experiment config file (TOML), as ``sosh run`` does; raises
    :class:`sosh.ConfigError` with the key to blame."""
    return Experiment.load(path)
