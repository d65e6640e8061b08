"""Methods written in Python: a rule gets the whole step as NumPy arrays and returns every
agent's input at once.

The simulator steps ``x_i[k+1] = x_i[k] - dt * u_i`` and asks the rule for ``u`` (N x dim)
once per step. What agent ``i`` received is in its rows: its own state ``own[i]`` and, over
its links ``offsets[i]:offsets[i+1]``, the broadcasts ``received[l]`` of ``neighbors[l]`` and
the desired displacements ``desired[l] = p_i - p_j``. A :class:`Rule` must compute ``u[i]``
from agent ``i``'s rows alone: that is what makes it a method a real agent could run. Only an
:class:`OracleRule` also gets the :class:`Truth` (who is attacked; the true states), and it is
marked as an oracle in every table, as the built-in oracle is.
"""

from __future__ import annotations

import copy
from typing import Any, Callable, Optional

import numpy as np

__all__ = ["Rule", "OracleRule", "RuleContext", "Step", "Truth", "rule"]


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


class RuleContext:
    """What is public when a trial starts: the topology, the formation and the step size.

    Attributes: ``n`` agents, state dimension ``dim``, step size ``dt``, the ``trial`` index,
    the CSR layout of the graph (``offsets``, N+1 ints; ``neighbors``, one sender per link),
    ``agent`` (the receiving agent of every link), ``degree`` (links per agent), ``desired``
    (links x dim, ``p_i - p_j`` per link) and the formation's ``positions`` (N x dim). The
    arrays are read-only.
    """

    __slots__ = ("n", "dim", "dt", "trial", "offsets", "neighbors", "agent", "degree",
                 "desired", "positions")

    def __init__(self, n: int, dim: int, dt: float, trial: int, offsets: np.ndarray,
                 neighbors: np.ndarray, desired: np.ndarray, positions: np.ndarray) -> None:
        self.n, self.dim, self.dt, self.trial = n, dim, dt, trial
        self.offsets = _readonly(offsets)
        self.neighbors = _readonly(neighbors)
        self.degree = _readonly(np.diff(offsets))
        self.agent = _readonly(np.repeat(np.arange(n, dtype=np.int64), self.degree))
        self.desired = _readonly(desired)
        self.positions = _readonly(positions)

    def __repr__(self) -> str:
        return (f"RuleContext(n={self.n}, dim={self.dim}, dt={self.dt}, trial={self.trial}, "
                f"links={len(self.neighbors)})")


class Step:
    """One step as every agent received it (read-only arrays).

    Attributes: ``k`` (the step), ``own`` (N x dim: row ``i`` is agent ``i``'s own state),
    ``received`` (links x dim: the broadcast of ``neighbors[l]`` as its receiver got it,
    spoofed when the sender is attacked), ``in_use`` (links bools: ``False`` where the link
    carries nothing a rule may use at this step: a message lost under
    ``network.missing = "absent"``, a link outside the current switching or proximity graph,
    a slot of a digraph whose arc is missing; leave such rows out, as every built-in method
    does), ``fresh`` (links bools: a message sent at this step arrived; ``False`` also on a
    link that holds its last value under ``missing = "hold"`` or is delayed), and from the
    trial's :class:`RuleContext` ``offsets``, ``neighbors``, ``agent``, ``degree``,
    ``desired``, ``n``, ``dim``, ``dt`` and ``context`` itself. On a static network with
    every message delivered at once both masks are all ``True``.
    """

    __slots__ = ("k", "own", "received", "in_use", "fresh", "context")

    def __init__(self, k: int, own: np.ndarray, received: np.ndarray,
                 context: RuleContext, arrivals: Optional[np.ndarray] = None) -> None:
        self.k = k
        self.own = own
        self.received = received
        self.context = context
        if arrivals is None:
            every = _readonly(np.ones(len(context.neighbors), dtype=bool))
            self.in_use, self.fresh = every, every
        else:
            # The simulator's codes per link: 0 arrived, 1 held, 2 absent.
            self.in_use = _readonly(arrivals != 2)
            self.fresh = _readonly(arrivals == 0)

    def __getattr__(self, name: str) -> Any:
        if name in RuleContext.__slots__:
            return getattr(self.context, name)
        raise AttributeError(name)

    def link_errors(self) -> np.ndarray:
        """``e_l = x_i - y_j - d_ij`` for every link ``l`` from ``i``'s view (links x dim)."""
        c = self.context
        return (self.own[c.agent] - self.received) - c.desired


class Truth:
    """What no agent has, for an :class:`OracleRule` only: ``states`` (N x dim, the true
    states, equal to ``Step.own``) and ``attacked`` (N bools: whose broadcast is spoofed at
    this step)."""

    __slots__ = ("states", "attacked")

    def __init__(self, states: np.ndarray, attacked: np.ndarray) -> None:
        self.states = states
        self.attacked = attacked


class Rule:
    """Base class of a method written in Python.

    Subclass it, set ``name`` (the method's name in every table, figure and file; by default
    the class name in lower case) and implement :meth:`control`; optionally :meth:`reset`.
    Every trial runs on a fresh ``copy.deepcopy`` of the object you pass, so state kept on
    ``self`` belongs to one trial. Add it to an experiment with
    :meth:`sosh.Experiment.with_rules`.
    """

    #: The method's name in tables and files (default: the class name in lower case).
    name: Optional[str] = None
    #: Whether the rule reads the truth (set by :class:`OracleRule`).
    oracle: bool = False

    def reset(self, context: RuleContext) -> None:
        """Called once at the start of every trial, before the first :meth:`control`."""

    def control(self, step: Step) -> Any:
        """Every agent's input ``u`` (an N x dim array) at one step."""
        raise NotImplementedError(f"{type(self).__name__}.control")

    def method_name(self) -> str:
        """The name the method appears under."""
        return self.name if self.name else type(self).__name__.lower()

    # The native module's entry points (one trial's copy of the rule).
    def _sosh_start(self, n: int, dim: int, dt: float, trial: int, offsets: np.ndarray,
                    neighbors: np.ndarray, desired: np.ndarray,
                    positions: np.ndarray) -> None:
        self._sosh_context = RuleContext(n, dim, dt, trial, offsets, neighbors, desired,
                                         positions)
        self.reset(self._sosh_context)

    def _sosh_step(self, k: int, own: np.ndarray, received: np.ndarray,
                   arrivals: Optional[np.ndarray] = None) -> np.ndarray:
        step = Step(k, _readonly(own), _readonly(received), self._sosh_context, arrivals)
        return np.ascontiguousarray(self.control(step), dtype=np.float64)


class OracleRule(Rule):
    """Base class of a method written in Python that also reads the :class:`Truth`: an oracle,
    which no real agent could run. Implement ``control(step, truth)``; everything else is as
    for :class:`Rule`."""

    oracle = True

    def control(self, step: Step, truth: Truth) -> Any:  # type: ignore[override]
        """Every agent's input ``u`` (an N x dim array) at one step, knowing the truth."""
        raise NotImplementedError(f"{type(self).__name__}.control")

    def _sosh_step(self, k: int, own: np.ndarray, received: np.ndarray,  # type: ignore[override]
                   attacked: Optional[np.ndarray] = None,
                   arrivals: Optional[np.ndarray] = None) -> np.ndarray:
        own = _readonly(own)
        step = Step(k, own, _readonly(received), self._sosh_context, arrivals)
        truth = Truth(own, _readonly(attacked if attacked is not None else np.zeros(0, bool)))
        return np.ascontiguousarray(self.control(step, truth), dtype=np.float64)


class _FunctionRule(Rule):
    def __init__(self, fn: Callable[[Step], Any], name: str) -> None:
        self._fn = fn
        self.name = name
        self.__doc__ = fn.__doc__

    def control(self, step: Step) -> Any:
        return self._fn(step)

    def __deepcopy__(self, memo: dict) -> "_FunctionRule":
        # The function is shared; anything else on the object is copied per trial.
        new = _FunctionRule(self._fn, self.name)  # type: ignore[arg-type]
        for k, v in self.__dict__.items():
            if k not in ("_fn", "name", "__doc__"):
                setattr(new, k, copy.deepcopy(v, memo))
        return new

    def __repr__(self) -> str:
        return f"sosh.rule({self._fn.__qualname__}, name={self.name!r})"


def rule(fn: Optional[Callable[[Step], Any]] = None, *, name: Optional[str] = None) -> Any:
    """A :class:`Rule` from a function ``fn(step) -> u``, as a decorator or a call.

    ``@sosh.rule`` names the method after the function; ``@sosh.rule(name="median")`` or
    ``sosh.rule(f, name="median")`` names it explicitly. Oracles are classes only: subclass
    :class:`OracleRule`.
    """
    def make(f: Callable[[Step], Any]) -> Rule:
        return _FunctionRule(f, name or f.__name__)

    return make(fn) if fn is not None else make
