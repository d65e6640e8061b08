"""Ctrl-C: a run stops with KeyboardInterrupt between steps of a Python rule (or trials of the
built-in methods), and an interrupted write leaves no folder and no staging folder."""

from __future__ import annotations

import _thread
import threading
import time

import numpy as np
import pytest

import sosh


class Slow(sosh.Rule):
    name = "slow"

    def control(self, step):
        time.sleep(0.002)
        return np.zeros((step.n, step.dim))


def test_a_rule_raising_keyboard_interrupt_stops_the_run():
    class Stop(sosh.Rule):
        name = "stop"

        def control(self, step):
            if step.k == 5:
                raise KeyboardInterrupt
            return np.zeros((step.n, step.dim))

    with pytest.raises(KeyboardInterrupt):
        sosh.run(sosh.Experiment.paper().with_rules(Stop()), quiet=True)


def test_interrupt_main_stops_a_long_run_at_once():
    # 30 trials x 200 steps x 2 ms: 12 s if it were not stopped.
    exp = sosh.Experiment.paper().replace(method=[{"kind": "none"}]).with_rules(Slow())
    timer = threading.Timer(0.3, _thread.interrupt_main)
    t0 = time.monotonic()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            sosh.run(exp, quiet=True)
    finally:
        timer.cancel()
    assert time.monotonic() - t0 < 2.0


def test_an_interrupted_write_leaves_nothing(tmp_path):
    exp = sosh.Experiment.paper().replace(method=[{"kind": "none"}]).with_rules(Slow())
    result = sosh.run(exp, trials=1, trajectories=True, quiet=True)
    out = tmp_path / "out"
    # Writing records the trajectories again (200 steps of the slow rule) and draws them.
    timer = threading.Timer(0.1, _thread.interrupt_main)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            result.write(out)
    finally:
        timer.cancel()
    assert list(tmp_path.iterdir()) == [], list(tmp_path.iterdir())
    # And it can be written afterwards.
    result.write(out)
    assert (out / "curves.parquet").exists()


def test_the_gil_is_released_while_rust_runs():
    # A 20 000-agent ring with W-MSR: about half a second of Rust, no Python rule.
    exp = sosh.Experiment.paper().replace(
        trials=1, graph={"kind": "circulant", "n": 20000, "k": 5}, trajectories=None,
        method=[{"kind": "wmsr", "f": 1, "variant": "standard"}])
    count = 0
    done = threading.Event()

    def spin():
        nonlocal count
        while not done.is_set():
            count += 1

    t = threading.Thread(target=spin)
    t.start()
    try:
        t0 = time.monotonic()
        sosh.run(exp, quiet=True)
        elapsed = time.monotonic() - t0
    finally:
        done.set()
        t.join()
    # A thread holding the GIL for the whole run would leave the spinner a few switch
    # intervals (5 ms each) per 100 ms tick; released, it spins for the whole run.
    assert elapsed > 0.05
    assert count > 100_000 * elapsed, (count, elapsed)
