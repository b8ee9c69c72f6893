"""The analysis subcommands of `gear-env`: JSON schema, files, bad input, --help."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from gear_env.cli import main


def test_classify_json_schema(capsys):
    assert main(["classify", "--omega", "1.2", "--json", "--transient", "300", "--periods", "400"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1
    d = json.loads(out)
    assert set(d) == {"regime", "period", "lyapunov", "dispersion", "model", "model_overrides"}
    assert d["model"] == "default" and d["model_overrides"] == {}
    assert d["regime"] in ("periodic", "quasi-periodic", "chaotic")
    assert d["period"] is None or (isinstance(d["period"], int) and d["period"] >= 1)
    assert isinstance(d["lyapunov"], float) and isinstance(d["dispersion"], float)
    assert d["regime"] == "chaotic" and d["period"] is None


def test_classify_periodic_json(capsys):
    assert main(["classify", "--omega", "0.464", "--json", "--mu", "0.0"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d == d | {"regime": "periodic", "period": 1}


def test_lyapunov_json(capsys):
    assert main(["lyapunov", "--omega", "0.7", "--json", "--periods", "200", "--transient", "100"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["exponent"] < 0 and len(d["convergence"]) == 4
    assert d["per_period"] == pytest.approx(d["exponent"] * 2 * np.pi / 0.7)


def test_bifurcation_and_timeseries_write_files(tmp_path, capsys):
    fig, data = tmp_path / "b.png", tmp_path / "b.npz"
    assert main(["bifurcation", "--omega-min", "1.1", "--omega-max", "1.3", "--num", "5",
                 "--points", "10", "--transient", "50", "--out", str(fig), "--data", str(data),
                 "--no-progress"]) == 0
    assert fig.stat().st_size > 5000
    d = np.load(data)
    assert d["up"].shape == (5, 10, 14) and d["down"].shape == (5, 10, 14)
    ts = tmp_path / "t.png"
    assert main(["timeseries", "--omega", "1.07", "--out", str(ts), "--periods", "8",
                 "--points", "50", "--transient", "50"]) == 0
    assert ts.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["bifurcation", "--omega-min", "1.2", "--omega-max", "1.0", "--num", "5", "--out", "x.png"],
         "--omega-max"),
        (["bifurcation", "--omega-min", "1.0", "--omega-max", "1.2", "--num", "0", "--out", "x.png"],
         "--num"),
        (["bifurcation", "--omega-min", "1.0", "--omega-max", "1.2", "--num", "3"], "--out"),
        (["classify", "--omega", "1.0", "--variance", "-0.1"], "--variance"),
        (["classify", "--omega", "-1"], "--omega"),
        (["lyapunov", "--omega", "1.0", "--periods", "0"], "--periods"),
        (["timeseries", "--omega", "1.0", "--out", "/nonexistent_dir/x.png", "--periods", "2",
          "--points", "2", "--transient", "0"], "--out"),
    ],
)
def test_bad_input_exit_2_one_line(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle.lstrip("-") in err and "Traceback" not in err


@pytest.mark.parametrize("cmd", ["classify", "lyapunov", "bifurcation", "timeseries", "reproduce"])
def test_help(cmd):
    r = subprocess.run([sys.executable, "-m", "gear_env", cmd, "--help"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0 and "usage: gear-env" in r.stdout


def test_reproduce_quick(tmp_path):
    """The report's numbers equal an independent run of the public analysis API."""
    import re

    from gear_env.analysis import regime as reg
    from gear_env.analysis.reproduce import PAPER_OMEGAS, QUICK, reproduce
    from gear_env.params import ModelParams

    path = reproduce(tmp_path, progress=False, quick=True)
    text = path.read_text()
    # Section 2: one row per paper ω with this model's regime, period and λ.
    rows = re.findall(r"^\| ([0-9.]+) \| [^|]+ \| (\S+) \| (\S+) \| ([+-][0-9.]+) \|", text, re.M)
    assert [float(w) for w, *_ in rows] == [w for w, _ in PAPER_OMEGAS]
    for w, regime, period, lam in rows:
        r = reg.classify(ModelParams(), float(w), transient=QUICK.transient, n_periods=QUICK.n_periods)
        assert regime == r.regime and period == (str(r.period) if r.period else "—"), w
        assert float(lam) == pytest.approx(r.lyapunov, abs=5e-5)  # printed to 4 decimals
    # Section 1: the deterministic regime counts of the grid sweep.
    m = re.search(r"Regimes on the grid \((\d+) points\): (\d+) periodic, (\d+) quasi-periodic, "
                  r"(\d+) chaotic", text)
    sweep = reg.classify_sweep(ModelParams(), reg._grid(0.46, 1.6, QUICK.step),
                               transient=QUICK.transient, n_periods=QUICK.n_periods)
    counts = [sum(r.regime == k for r in sweep) for k in ("periodic", "quasi-periodic", "chaotic")]
    assert [int(g) for g in m.groups()] == [len(sweep), *counts]
    assert "Every run stayed finite with |x| ≤ 1e3." in text
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert len(pngs) == 21  # 18 + the two sensitivity figures (issue 13) + the chaos map
    # Section 9: the (ω, variance) map's rows agree with its saved data.
    cm = np.load(tmp_path / "chaos_map_variance.npz")
    assert cm["regime"].shape == (len(cm["values"]), len(cm["omega"]), cm["lyapunov"].shape[2])
    assert "## 9. The (ω, variance) chaos map" in text and "| 0.00522 |" in text
    for name in pngs:
        assert f"]({name})" in text  # every figure is embedded
