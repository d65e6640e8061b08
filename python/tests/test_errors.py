"""Config errors from Python are the TOML files' errors: the same key and message, raised as
`sosh.ConfigError`, whether the config comes from a file, TOML text or a dict."""

from __future__ import annotations

import numpy as np
import pytest

import sosh

PAPER = sosh.Experiment.paper().to_dict()


def with_changes(**changes):
    d = dict(PAPER)
    d.update(changes)
    return d


@pytest.mark.parametrize(
    "changes, key",
    [
        ({"graph": {"kind": "ring", "n": 5}}, "graph.kind"),
        ({"graph": {"kind": "circulant", "n": 5, "k": 9}}, "graph.k"),
        ({"method": [{"kind": "none"}, {"kind": "wmsr", "f": 1}, {"kind": "huber", "c": -1.0}]},
         "method[2].c"),
        ({"trials": 0}, "trials"),
        ({"dt": "fast"}, "dt"),
        ({"attack": {"agents": [9], "kind": "bias", "vector": [3.0, 3.0]}}, "attack.agents"),
        ({"initial": {"states": [[0.0, 0.0]] * 4}}, "initial.states"),
        ({"colour": "blue"}, "colour"),
    ],
)
def test_dict_errors_name_the_key_as_the_toml_ones_do(changes, key, cli, tmp_path):
    d = with_changes(**changes)
    with pytest.raises(sosh.ConfigError) as err:
        sosh.Experiment.from_dict(d)
    assert err.value.key.startswith(key), (err.value.key, key)
    assert str(err.value) == f"{err.value.key}: {err.value.message}"
    # The command line reports the same line for the same config as a file.
    toml_text = sosh.Experiment.paper().to_toml()
    assert sosh.Experiment.from_toml(toml_text).trials == 30
    path = tmp_path / "bad.toml"
    path.write_text(_as_toml(d))
    with pytest.raises(sosh.ConfigError) as from_file:
        sosh.load(path)
    assert from_file.value.key == err.value.key
    assert from_file.value.message == err.value.message
    proc = cli("run", path, "--out", tmp_path / "out", check=False)
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"error: {from_file.value}"
    assert not (tmp_path / "out").exists()


def _as_toml(d) -> str:
    """TOML text of a dict, written by sosh itself (sweep files use the same writer)."""
    return sosh._sosh.dumps_toml(d)


def test_toml_syntax_errors_carry_line_and_column():
    with pytest.raises(sosh.ConfigError) as err:
        sosh.Experiment.from_toml("name = \"x\"\ntrials = = 3\n")
    assert "line 2" in err.value.message


def test_a_missing_file_is_a_config_error_naming_it(tmp_path):
    with pytest.raises(sosh.ConfigError) as err:
        sosh.load(tmp_path / "nope.toml")
    assert err.value.key.endswith("nope.toml")


def test_values_python_has_and_toml_has_not():
    with pytest.raises(sosh.ConfigError) as err:
        sosh.Experiment.from_dict(with_changes(dt=None))
    assert err.value.key == "dt" and "None" in err.value.message
    with pytest.raises(sosh.ConfigError) as err:
        sosh.Experiment.from_dict(with_changes(seed=2**70))
    assert err.value.key == "seed"
    with pytest.raises(sosh.ConfigError) as err:
        sosh.Experiment.from_dict(with_changes(graph={"kind": "complete", "n": object()}))
    assert err.value.key == "graph.n"


def test_numpy_values_stand_for_lists_and_numbers():
    states = np.linspace(0.0, 1.0, 10).reshape(5, 2)
    exp = sosh.Experiment.from_dict(with_changes(
        initial={"states": states}, trials=np.int64(3), dt=np.float32(0.05),
        formation={"kind": "positions", "positions": np.eye(5, 2)}))
    d = exp.to_dict()
    assert d["initial"]["states"] == states.tolist()
    assert d["trials"] == 3 and abs(d["dt"] - 0.05) < 1e-9
    # Explicit states are the same in every trial.
    curves = sosh.run(exp, quiet=True).curves
    first = curves.filter(curves["k"] == 0)["V"].unique()
    assert first.len() == 1


def test_pickled_config_errors_keep_key_and_message():
    import pickle

    e = sosh.ConfigError("method[2].c", "must be > 0, got -1", "method[2].c: must be > 0, got -1")
    back = pickle.loads(pickle.dumps(e))
    assert (back.key, back.message, str(back)) == (e.key, e.message, str(e))


def test_a_run_without_methods_is_refused_with_the_cli_message():
    exp = sosh.Experiment.paper().replace(method=[])
    assert exp.methods == []
    with pytest.raises(sosh.ConfigError) as err:
        sosh.run(exp, quiet=True)
    assert err.value.key == "method"
