"""Methods written in Python: a NumPy median filter equals the Rust median filter of
`crates/cli/examples/custom_method.rs` to the bit, rules see only what they should, and their
errors come back as Python exceptions."""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest

import sosh


class Median(sosh.Rule):
    """u_i = deg_i * median_j e_ij per coordinate, vectorised over all agents (any degrees)."""

    name = "median"

    def control(self, step):
        c = step.context
        e = step.link_errors()
        lo = c.offsets[:-1] + (c.degree - 1) // 2
        hi = c.offsets[:-1] + c.degree // 2
        has = c.degree > 0
        u = np.zeros((c.n, c.dim))
        for d in range(c.dim):
            s = e[np.lexsort((e[:, d], c.agent)), d]
            u[has, d] = c.degree[has] * (0.5 * (s[lo[has]] + s[hi[has]]))
        return u


def custom_method_setup():
    """The experiment of `crates/cli/examples/custom_method.rs`."""
    return sosh.Experiment.paper().replace(
        name="custom_method", trajectories=None,
        method=[{"kind": "none"}, {"kind": "wmsr", "f": 1, "variant": "standard"}],
    ).with_rules(Median())


def bits(s: pl.Series) -> np.ndarray:
    return s.fill_null(0.0).to_numpy().view(np.uint64)


def test_numpy_median_equals_the_rust_median_to_the_bit(cargo_example, tmp_path):
    out = tmp_path / "rust"
    cargo_example("custom_method", out)
    result = sosh.run(custom_method_setup(), quiet=True)
    assert result.methods == ["none", "wmsr_standard", "median"]
    ref = pl.read_parquet(out / "curves.parquet")
    got = result.curves
    assert got.select("method", "trial", "k").equals(ref.select("method", "trial", "k"))
    # Same arithmetic in the same order: (x_i - y_j) - d_ij, the middle order statistics,
    # 0.5 (a + b), deg * median, then the runner's x_i - dt u_i. So the same bits.
    assert np.array_equal(bits(got["V"]), bits(ref["V"]))
    ref_trials = pl.read_parquet(out / "trials.parquet")
    for col in ("V100", "Vinf", "AUC"):
        assert np.array_equal(bits(result.trials[col]), bits(ref_trials[col])), col
    assert result.table() == (out / "table.md").read_text()


def test_a_rule_appears_under_its_name_in_every_table_and_file(tmp_path):
    result = sosh.run(custom_method_setup().replace(trials=3), trajectories=True, quiet=True)
    for df in (result.curves, result.trials, result.summary, result.trajectories):
        assert "median" in df["method"].unique().to_list()
    assert "| median |" in result.table()
    files = result.write(tmp_path / "out")
    assert any(p.name == "paths.png" for p in files)
    config = (tmp_path / "out" / "config.toml").read_text()
    assert 'kind = "custom"' in config and 'name = "median"' in config


def test_each_trial_gets_a_fresh_copy_and_its_context():
    class Counting(sosh.Rule):
        name = "counting"

        def __init__(self):
            self.calls = 0
            self.seen = []

        def reset(self, context):
            assert self.calls == 0, "a trial starts from a fresh copy"
            assert context.n == 5 and context.dim == 2 and context.dt == 0.05
            assert context.offsets.tolist() == [0, 4, 8, 12, 16, 20]
            assert context.desired.shape == (20, 2) and context.positions.shape == (5, 2)
            assert not context.offsets.flags.writeable

        def control(self, step):
            self.calls += 1
            assert step.own.shape == (5, 2) and step.received.shape == (20, 2)
            assert not hasattr(step, "attacked"), "a local rule never sees the truth"
            return np.zeros((step.n, step.dim))

    template = Counting()
    sosh.run(sosh.Experiment.paper().replace(method=[]).with_rules(template), trials=3,
             quiet=True)
    assert template.calls == 0, "the object passed in is a template, never run itself"


class Masks(sosh.Rule):
    """Records what every step says of its links (class-level: the trials' copies share it)."""

    name = "masks"
    seen: list = []

    def control(self, step):
        assert not step.in_use.flags.writeable and not step.fresh.flags.writeable
        Masks.seen.append((step.k, step.in_use.copy(), step.fresh.copy()))
        return np.zeros((step.n, step.dim))


def masks_of(exp):
    Masks.seen = []
    sosh.run(exp.replace(method=[], trajectories=None).with_rules(Masks()), trials=1,
             quiet=True)
    return Masks.seen


def test_rules_see_which_links_are_in_use_and_which_are_fresh():
    paper = sosh.Experiment.paper()
    static = masks_of(paper)
    assert len(static) == 200 and all(u.all() and f.all() for _, u, f in static)
    for missing in ("absent", "hold"):
        seen = masks_of(paper.replace(network={"loss": 0.5, "missing": missing}))
        assert seen[0][1].all() and seen[0][2].all(), "every link delivers step 0"
        in_use = np.array([u for _, u, _ in seen[1:]])
        fresh = np.array([f for _, _, f in seen[1:]])
        # 199 steps x 20 links lost with probability 0.5 each.
        assert abs(fresh.mean() - 0.5) < 0.05, missing
        if missing == "absent":
            assert np.array_equal(in_use, fresh)
        else:
            assert in_use.all()


class MaskedNone(sosh.Rule):
    """No mitigation on the links in use: u_i = sum of e_ij over them."""

    name = "masked_none"
    masked = True

    def control(self, step):
        e = step.link_errors()
        if self.masked:
            e = np.where(step.in_use[:, None], e, 0.0)
        u = np.zeros((step.n, step.dim))
        np.add.at(u, step.agent, e)
        return u


def test_a_rule_that_leaves_out_absent_links_follows_the_built_in_none():
    exp = sosh.Experiment.paper().replace(
        method=[{"kind": "none"}], trajectories=None,
        network={"loss": 0.3, "missing": "absent"})
    unmasked = MaskedNone()
    unmasked.masked = False
    unmasked.name = "unmasked_none"
    result = sosh.run(exp.with_rules(MaskedNone(), unmasked), trials=4, quiet=True)
    v = {m: result.curves.filter(pl.col("method") == m)["V"].to_numpy()
         for m in ("none", "masked_none", "unmasked_none")}
    assert np.allclose(v["masked_none"], v["none"], rtol=1e-12, atol=1e-15)
    # Reading the rows of absent links as if they were messages is another run.
    assert not np.allclose(v["unmasked_none"], v["none"], rtol=1e-6)


def test_oracle_rules_see_the_truth_and_are_marked_as_oracles():
    class TrueConsensus(sosh.OracleRule):
        """Plain consensus on the true states: the attack does nothing to it."""

        name = "true_consensus"

        def control(self, step, truth):
            c = step.context
            assert truth.attacked.tolist() == [False, False, True, False, False]
            e = (truth.states[c.agent] - truth.states[c.neighbors]) - c.desired
            u = np.zeros((c.n, c.dim))
            np.add.at(u, c.agent, e)
            return u

    result = sosh.run(sosh.Experiment.paper().replace(method=[{"kind": "none"}])
                      .with_rules(TrueConsensus()), trials=3, quiet=True)
    s = result.summary.filter(pl.col("metric") == "Vinf")
    oracle = dict(zip(s["method"].to_list(), s["oracle"].to_list()))
    assert oracle == {"none": False, "true_consensus": True}
    vinf = dict(zip(s["method"].to_list(), s["value"].to_list()))
    assert abs(vinf["none"] - 1.44) < 1e-9 and vinf["true_consensus"] < 1e-12


def test_function_rules_and_their_names():
    @sosh.rule
    def plain(step):
        u = np.zeros((step.n, step.dim))
        np.add.at(u, step.agent, step.link_errors())
        return u

    assert plain.method_name() == "plain"
    named = sosh.rule(plain._fn, name="plain2")
    result = sosh.run(sosh.Experiment.paper().replace(method=[{"kind": "none"}])
                      .with_rules(plain, named), trials=2, quiet=True)
    v = result.trials.pivot(on="method", index="trial", values="Vinf")
    # Plain consensus in NumPy is no mitigation (equal up to summation order).
    assert np.allclose(v["plain"].to_numpy(), v["none"].to_numpy(), rtol=1e-12, atol=1e-12)
    assert v["plain"].to_list() == v["plain2"].to_list()


def test_rule_errors_are_raised_as_python_errors():
    @sosh.rule(name="broken")
    def broken(step):
        if step.k == 3:
            raise ZeroDivisionError("no")
        return np.zeros((step.n, step.dim))

    with pytest.raises(ZeroDivisionError):
        sosh.run(sosh.Experiment.paper().with_rules(broken), quiet=True)

    @sosh.rule(name="misshapen")
    def misshapen(step):
        return np.zeros(step.n)

    with pytest.raises(ValueError, match=r"misshapen.*shape \(5,\), expected \(5, 2\)"):
        sosh.run(sosh.Experiment.paper().with_rules(misshapen), trials=1, quiet=True)


def test_a_rule_name_clash_and_a_bad_name_are_config_errors():
    clash = sosh.rule(lambda s: np.zeros((s.n, s.dim)), name="huber")
    with pytest.raises(sosh.ConfigError) as err:
        sosh.run(sosh.Experiment.paper().with_rules(clash), quiet=True)
    assert err.value.key == "method" and "huber" in err.value.message
    bad = sosh.rule(lambda s: np.zeros((s.n, s.dim)), name="a/b")
    with pytest.raises(sosh.ConfigError) as err:
        sosh.run(sosh.Experiment.paper().with_rules(bad), quiet=True)
    assert err.value.key == "method[7].name"


def test_progress_is_shown_unless_quiet(capsys, root):
    sosh.run(root / "configs/paper.toml", trials=2)
    assert "paper" in capsys.readouterr().err
    sosh.run(root / "configs/paper.toml", trials=2, quiet=True)
    assert capsys.readouterr().err == ""
