"""Named models (issue 18): ModelParams.preset, --model, env model=, and the records."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from gear_env import dynamics as dyn
from gear_env.cli import main
from gear_env.params import MODEL_NAMES, PRESET_FIELDS, PRESETS, ModelParams


def _json(capsys, *argv):
    assert main(list(argv)) == 0
    return json.loads(capsys.readouterr().out)


def test_default_preset_is_model_md_bit_for_bit():
    a, b = ModelParams.preset("default"), ModelParams()
    assert a == b and hash(a) == hash(b) and repr(a) == repr(b)
    assert a.pack().tobytes() == b.pack().tobytes()
    for ta, tb in zip(dyn.mesh_tables(a, 256), dyn.mesh_tables(b, 256), strict=True):
        assert np.asarray(ta).tobytes() == np.asarray(tb).tobytes()
    assert b.model == "default" and b.model_overrides == {} and b.model_label == "default"


def test_printed_preset_is_the_closest_reading_of_section_8():
    p = ModelParams.preset("printed")
    assert (p.coupling, p.stiffness, p.friction) == ("linear", "contact-length", "lambda")
    # Only the preset fields differ from MODEL.md.
    assert p.replace(**PRESETS["default"]) == ModelParams()
    assert p.model_record() == {"model": "printed", "model_overrides": {}}
    q = ModelParams.preset("printed", friction="eta", mu=0.2)
    assert q.model_overrides == {"friction": "eta"} and q.model_label == "printed, friction=eta"
    # replace keeps the name; a field set back to MODEL.md's shows as an override.
    assert p.replace(stiffness="constant").model_label == "printed, stiffness=constant"
    assert set(PRESET_FIELDS) == set(PRESETS["default"]) and MODEL_NAMES == ("default", "printed")


def test_unknown_model_is_one_sentence():
    with pytest.raises(ValueError, match=r"^`model` must be one of 'default', 'printed', got 'paper'\.$"):
        ModelParams.preset("paper")


def test_classify_printed_onset_lies_between_1_05_and_1_10(capsys):
    """The issue's acceptance check, at the CLI's default run lengths."""
    hi = _json(capsys, "classify", "--model", "printed", "--omega", "1.10", "--json")
    lo = _json(capsys, "classify", "--model", "printed", "--omega", "1.05", "--json")
    assert hi["regime"] == "chaotic" and lo["regime"] != "chaotic"
    assert hi["model"] == lo["model"] == "printed" and hi["model_overrides"] == {}


def test_explicit_reading_overrides_one_field_and_the_record_says_so(capsys):
    short = ["--omega", "1.1", "--transient", "10", "--periods", "64", "--json"]
    base = _json(capsys, "classify", "--model", "printed", *short)
    eta = _json(capsys, "classify", "--model", "printed", "--friction", "eta", *short)
    same = _json(capsys, "classify", "--model", "printed", "--stiffness", "contact-length", *short)
    assert eta["model_overrides"] == {"friction": "eta"} and same["model_overrides"] == {}
    assert same["lyapunov"] == base["lyapunov"]
    # --model default with the printed fields spelled out is the same computation.
    spelled = _json(capsys, "classify", "--coupling", "linear", "--stiffness", "contact-length", *short)
    assert spelled["lyapunov"] == base["lyapunov"]
    assert spelled["model"] == "default"
    assert spelled["model_overrides"] == {"coupling": "linear", "stiffness": "contact-length"}
    pts = _json(capsys, "poincare", "--model", "printed", "--omega", "1.1", "--transient", "5",
                "--periods", "3", "--json")
    assert pts["model"] == "printed" and len(pts["points"]) == 3


def test_bad_model_exits_2_with_one_line(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["classify", "--model", "paper", "--omega", "1.1"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--model" in err and "'paper'" in err


def test_bifurcation_and_map_records_name_the_model(tmp_path, capsys):
    data = tmp_path / "b.npz"
    assert main(["bifurcation", "--model", "printed", "--omega-min", "1.0", "--omega-max", "1.1",
                 "--num", "2", "--transient", "5", "--points", "3", "--data", str(data),
                 "--no-progress"]) == 0
    with np.load(data) as z:
        assert str(z["meta_model"]) == "printed"
    m = tmp_path / "m.npz"
    assert main(["map", "--model", "printed", "--friction", "eta", "--omega-min", "1.0",
                 "--omega-max", "1.1", "--num-omega", "2", "--param", "variance", "--param-min",
                 "0", "--param-max", "0", "--num-param", "1", "--transient", "5", "--periods",
                 "64", "--workers", "1", "--data", str(m), "--no-progress"]) == 0
    with np.load(m) as z:
        opts = json.loads(str(z["options"]))
    assert opts["model"] == "printed" and opts["model_overrides"] == {"friction": "eta"}
    capsys.readouterr()


def test_env_model_keyword(monkeypatch):
    from gear_env._compat import NATIVE_VECTOR
    from gear_env.envs import HelicalGearEnv
    from gear_env.envs import episodes as cm
    from gear_env.envs.vector import HelicalGearVectorEnv

    env = HelicalGearEnv(warmup_periods=5)
    assert env.params == ModelParams() and env.params.model == "default"
    assert env.config.stiffness == "constant"
    printed = HelicalGearEnv(model="printed", warmup_periods=5)
    assert printed.params == ModelParams.preset("printed") and printed.params.model == "printed"
    assert printed.config.stiffness == "contact-length"
    over = HelicalGearEnv(model="printed", stiffness="constant", warmup_periods=5)
    assert over.params.model_overrides == {"stiffness": "constant"}
    if NATIVE_VECTOR:  # the native vector env needs Gymnasium 1.x (gear_env._compat)
        vec = HelicalGearVectorEnv(2, model="printed", stiffness="constant", warmup_periods=5)
        assert vec.params.model_overrides == {"stiffness": "constant"}
    with pytest.raises(ValueError, match="`model` must be one of"):
        HelicalGearEnv(model="paper")
    # The "chaotic" window cache: one analysis per model.
    seen = []

    def fake(params, *, variance, steps_per_period):
        seen.append(params.model)
        return ((1.10, 1.18),) if params.model == "printed" else ((1.19, 1.23),)

    import gear_env.analysis.regime as reg

    monkeypatch.setattr(reg, "chaotic_windows", fake)
    monkeypatch.setattr(cm, "_WINDOW_CACHE", {})
    e1 = HelicalGearEnv(model="printed", omega0="chaotic", variance=0.0, warmup_periods=5)
    e2 = HelicalGearEnv(omega0="chaotic", variance=0.0, warmup_periods=5)
    HelicalGearEnv(model="printed", omega0="chaotic", variance=0.0, warmup_periods=5)
    assert seen == ["printed", "default"]
    _, info = e1.reset(seed=1)
    assert 1.10 <= info["omega0"] <= 1.18
    _, info = e2.reset(seed=1)
    assert 1.19 <= info["omega0"] <= 1.23


def test_agents_evaluate_through_env_kwargs(capsys):
    from agents.evaluate import main as evaluate_main

    code = evaluate_main(["--agent", "no-control", "--episodes", "1", "--seed", "3", "--env-kwargs",
                          "model=printed", "warmup_periods=20", "--json", "--no-progress"])
    assert code == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["episodes"] == 1 and np.isfinite(summary["mean_return"])


def test_training_config_records_the_model(tmp_path):
    from agents.learning.training import train

    res = train("a2c", out=tmp_path / "a2c", n_envs=2, timesteps=16,
                env_kwargs={"warmup_periods": 20, "steps_per_period": 32, "model": "printed"},
                hyperparams={"policy_kwargs": "dict(net_arch=[8])", "n_steps": 8},
                progress_bar=False, tensorboard=False, eval_freq=10**9)
    cfg = yaml.safe_load(res.config_path.read_text())
    assert cfg["env_model"] == {"model": "printed", "model_overrides": {}}
    assert cfg["env_kwargs"]["model"] == "printed"


def test_reproduce_printed_quick_draws_every_figure_and_the_claim_table(tmp_path, monkeypatch, capsys):
    """`gear-env reproduce --model printed --quick` on shrunken quick grids (a few seconds)."""
    import re

    from gear_env.analysis import regime as reg
    from gear_env.analysis import reproduce as rep
    from gear_env.analysis import sensitivity as sens

    tiny = rep._Settings(6, 4, 5, 40, 0.25, 0.05, 5, 64)
    monkeypatch.setenv("GEAR_ENV_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(rep, "QUICK", tiny)
    monkeypatch.setattr(rep, "MAP_QUICK", (5, 64, 1))
    monkeypatch.setattr(sens, "QUICK", sens.Settings(det_step=0.5, noise_step=0.4, det_refine=(),
                                                     noise_refine=(), transient=5, n_periods=64,
                                                     steps_per_period=64))
    out = tmp_path / "printed"
    assert main(["reproduce", "--model", "printed", "--quick", "--out", str(out), "--no-progress"]) == 0
    text = (out / "REPORT.md").read_text()
    assert "The model is the named model `printed`" in text
    # The first table of the report is the claim table, printed and default side by side.
    first = text[text.index("\n|") + 1:].split("\n\n")[0]
    head = first.splitlines()[0]
    assert head == ("| claim | paper | `printed`: λ | `printed`: D | `default`: λ | `default`: D |")
    rows = {r.split(" | ")[0].lstrip("| "): r for r in first.splitlines()[2:]}
    assert "chaos at 1.069" in rows and "onset falls with the variance" in rows
    for name, col in (("printed", 2), ("default", 4)):
        r = reg.classify(ModelParams.preset(name), 0.464, transient=tiny.transient,
                         n_periods=tiny.n_periods)
        cell = rows["P1 at 0.464"].split(" | ")[col]
        assert cell.startswith(f"{rep._regime_short(r)}, λ = {r.lyapunov:+.4f}"), (name, cell)
    # Section 2 is drawn from the printed model.
    row = re.search(r"^\| 1\.194 \| [^|]+ \| (\S+) \|", text, re.M).group(1)
    assert row == reg.classify(ModelParams.preset("printed"), 1.194, transient=tiny.transient,
                               n_periods=tiny.n_periods).regime
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert len(pngs) == 21 and all(f"]({n})" in text for n in pngs)
    with np.load(out / "chaos_map_variance.npz") as z:
        assert json.loads(str(z["options"]))["model"] == "printed"
    capsys.readouterr()
