"""Divergence is never silent, errors are one line, outputs are checked before the work.

Issue 11 item 3 and issue 14 item 5. Every subcommand that integrates the model is run
at ω = 0.001 with the default 256 steps per period (h = 24.5 in τ, far beyond RK4's
stability, measured to diverge in period 1) or with a forcing that blows the state past
|x| = 1e3; each must exit 3 with one line naming the period, the cause and the fix,
or (bifurcation) mark and count the diverged values.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import gear_env
from gear_env import _validate as v
from gear_env import cli
from gear_env.analysis import bifurcation as bif
from gear_env.analysis import regime as reg
from gear_env.analysis import reproduce as rep
from gear_env.analysis.lyapunov import finite_time_lyapunov, lyapunov, lyapunov_sweep
from gear_env.analysis.poincare import poincare_section
from gear_env.analysis.timeseries import time_series
from gear_env.params import ModelParams

COARSE = "diverged at period 1: ω = 0.001 with 256 steps per period is too coarse"
FIX = "raise --steps-per-period to at least 6284"  # ceil(2π / (0.001 · 1)): h ≤ 1


def run(capsys, *argv):
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(err: str, command: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"gear-env {command}: error: ")
    return lines[0]


@pytest.mark.parametrize(
    "argv",
    [
        ["poincare", "--omega", "0.001", "--periods", "3", "--transient", "0", "--json"],
        ["poincare", "--omega", "0.001", "--periods", "3", "--transient", "4"],
        ["classify", "--omega", "0.001", "--transient", "0", "--periods", "64", "--json"],
        ["lyapunov", "--omega", "0.001", "--transient", "0", "--periods", "3", "--json"],
        ["timeseries", "--omega", "0.001", "--transient", "0", "--periods", "2", "--points", "2",
         "--out", "OUT/ts.png"],
        ["timeseries", "--omega", "0.001", "--transient", "3", "--periods", "2", "--points", "2",
         "--out", "OUT/ts.png"],
    ],
)
def test_diverging_subcommand_exits_3_with_one_line(capsys, tmp_path, argv):
    argv = [a.replace("OUT", str(tmp_path)) for a in argv]
    code, out, err = run(capsys, *argv)
    assert code == cli.EXIT_DIVERGED
    assert out == ""  # nothing half-printed, no NaN, no invalid JSON
    line = one_error_line(err, argv[0])
    assert COARSE in line and line.endswith(FIX + ".")
    assert not (tmp_path / "ts.png").exists()


def test_poincare_json_is_strict_and_matches_the_api(capsys):
    code, out, _ = run(capsys, "poincare", "--omega", "0.7", "--transient", "20", "--periods", "3",
                       "--json")
    assert code == 0
    data = json.loads(out, parse_constant=lambda c: pytest.fail(f"non-strict JSON constant {c}"))
    sec = poincare_section(ModelParams(), 0.7, transient=20, n_points=3)
    assert np.array_equal(np.array(data["points"]), sec.points)


def test_dump_json_refuses_nan(capsys):
    with pytest.raises(ValueError):
        cli.dump_json({"x": math.nan})


def test_blow_up_with_a_fine_step_names_the_limit():
    # f_at = 1e5: the forcing alone drives |x| far past 1e3 in the first period at h = 0.035.
    p = ModelParams(f_at=1e5)
    with pytest.raises(gear_env.DivergenceError) as e:
        poincare_section(p, 0.7, transient=0, n_points=5)
    assert e.value.period == 1
    assert "> 1000" in str(e.value) and "fine step" in str(e.value)
    assert "check the model parameters" in e.value.fix


def test_analysis_functions_raise_divergence_error_with_the_period():
    for call in (
        lambda: poincare_section(None, 0.001, transient=3, n_points=2),
        lambda: time_series(None, 0.001, transient=0, n_periods=2, n_points=2),
        lambda: lyapunov(None, 0.001, transient=0, n_periods=3),
        lambda: lyapunov_sweep(None, [0.7, 0.001], transient=0, n_periods=3),
        lambda: reg.classify_sweep(None, [0.001], transient=0, n_periods=64),
        lambda: finite_time_lyapunov(np.zeros(14), np.full(3, 0.001)),
        lambda: finite_time_lyapunov(np.zeros(14), np.full(3, 0.001), delta_xi=np.zeros(3)),
    ):
        with pytest.raises(gear_env.DivergenceError) as e:
            call()
        assert isinstance(e.value, ValueError)
        assert e.value.period == 1 and e.value.omega == 0.001
        assert "too coarse" in e.value.cause and "steps_per_period" in e.value.fix


def test_divergence_period_is_the_first_bad_one():
    # Independent check of `locate_divergence`: iterate the map one period at a time.
    from gear_env import dynamics as dyn

    omega = 0.00946  # h = 2.6, at the edge of RK4 stability: measured to blow up in period 11
    x = np.zeros(14)
    first = None
    for k in range(1, 60):
        x = dyn.period_map(x, [omega])[-1] if np.all(np.isfinite(x)) else x
        if not (np.all(np.isfinite(x)) and np.max(np.abs(x)) <= 1e3):
            first = k
            break
    assert first is not None and first > 1
    with pytest.raises(gear_env.DivergenceError) as e:
        poincare_section(None, omega, transient=0, n_points=60)
    assert e.value.period == first


def test_bifurcation_marks_and_counts_diverged_values(capsys, tmp_path):
    data = tmp_path / "b.npz"
    code, out, err = run(capsys, "bifurcation", "--omega-min", "0.001", "--omega-max", "0.7",
                         "--num", "3", "--transient", "5", "--points", "3", "--data", str(data),
                         "--no-progress")
    assert code == 0
    assert err.strip().splitlines() == [
        "gear-env bifurcation: 1 of 3 ω values diverged (NaN in the data, left out of the figure): "
        "ω = 0.001; raise --steps-per-period for low ω"
    ]
    with np.load(data) as z:
        assert z["diverged"].tolist() == [True, False, False]
        assert np.all(np.isnan(z["up"][0])) and np.all(np.isfinite(z["up"][1:]))
    # The sweep restarted from zero after the diverged value: ω = 0.7 equals a sweep
    # over (0.3505, 0.7) alone.
    alone = bif.bifurcation(None, [0.3505, 0.7], transient=5, n_points=3, direction="up")
    assert alone.n_diverged == 0
    with np.load(data) as z:
        assert np.array_equal(z["up"][2], alone.up[1])
    fresh = bif.bifurcation(None, [0.001, 0.3505, 0.7], transient=5, n_points=3, fresh=True)
    assert fresh.diverged.tolist() == [True, False, False] and fresh.n_diverged == 1


def test_reproduce_reports_divergence(capsys, tmp_path, monkeypatch):
    # The paper's settings do not diverge; a forcing of 1e5 does, from the first sweep on.
    tiny = rep._Settings(3, 3, 2, 2, 0.5, 0.5, 2, 64)
    monkeypatch.setattr(rep, "QUICK", tiny)
    monkeypatch.setattr(rep, "ModelParams", lambda: ModelParams(f_at=1e5))
    code, out, err = run(capsys, "reproduce", "--out", str(tmp_path / "r"), "--quick",
                         "--no-progress")
    assert code == cli.EXIT_DIVERGED
    line = one_error_line(err, "reproduce")
    assert "diverged at period 1:" in line and "> 1000" in line
    assert not (tmp_path / "r" / "REPORT.md").exists()


# ----------------------------------------------------------------------------------
# One-line argparse errors
# ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "argv, words",
    [
        (["poincare"], "the following arguments are required: --omega"),
        (["poincare", "--omega", "abc"], "argument --omega: invalid float value: 'abc'"),
        (["nosuch"], "invalid choice: 'nosuch'"),
        (["bifurcation", "--omega-min", "1", "--omega-max", "2", "--num", "3", "--direction", "x"],
         "argument --direction: invalid choice: 'x'"),
    ],
)
def test_argparse_errors_are_one_line_exit_2(capsys, argv, words):
    with pytest.raises(SystemExit) as e:
        cli.main(argv)
    assert e.value.code == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert words in lines[0] and "usage:" not in lines[0]


# ----------------------------------------------------------------------------------
# Output paths are checked before the work starts
# ----------------------------------------------------------------------------------


@pytest.fixture
def no_work(monkeypatch):
    def fail(*a, **k):
        pytest.fail("the integration started before the output path was checked")

    monkeypatch.setattr(bif, "bifurcation", fail)
    import gear_env.analysis.timeseries as tsm

    monkeypatch.setattr(tsm, "time_series", fail)
    monkeypatch.setattr(rep, "reproduce", fail)


@pytest.mark.parametrize(
    "argv, words",
    [
        (["bifurcation", "--omega-min", "0.5", "--omega-max", "0.7", "--num", "3", "--out", "x.txt"],
         "`--out` must end in .png or .pdf or .svg, got 'x.txt'."),
        (["bifurcation", "--omega-min", "0.5", "--omega-max", "0.7", "--num", "3", "--data", "x.csv"],
         "`--data` must end in .npz, got 'x.csv'."),
        (["bifurcation", "--omega-min", "0.5", "--omega-max", "0.7", "--num", "3", "--out",
          "TMP/missing/b.png"], "must be in an existing directory"),
        (["timeseries", "--omega", "0.7", "--out", "TMP/missing/t.png"], "must be in an existing directory"),
        (["timeseries", "--omega", "0.7", "--out", "TMP"], "`--out` must end in"),
        (["timeseries", "--omega", "0.7", "--out", "TMP/dir.png"], "must be a file, got the directory"),
        (["reproduce", "--out", "TMP/file.txt"], "`--out` must be a directory, got the file"),
    ],
)
def test_output_paths_are_checked_first(capsys, tmp_path, no_work, argv, words):
    (tmp_path / "dir.png").mkdir()
    (tmp_path / "file.txt").write_text("x")
    argv = [a.replace("TMP", str(tmp_path)) for a in argv]
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert words in one_error_line(err, argv[0])


# ----------------------------------------------------------------------------------
# The regime cache never stores an empty or failed result
# ----------------------------------------------------------------------------------


def test_chaotic_windows_refuses_absurd_variance_before_any_work(tmp_path, monkeypatch):
    monkeypatch.setenv("GEAR_ENV_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(reg, "classify_sweep", lambda *a, **k: pytest.fail("swept"))
    with pytest.raises(ValueError, match=r"^`variance` must be at most 1 .*got 1000000.0\.$"):
        reg.chaotic_windows(variance=1e6)
    assert list(tmp_path.iterdir()) == []


def test_chaotic_windows_does_not_cache_empty_or_failed(tmp_path, monkeypatch):
    monkeypatch.setenv("GEAR_ENV_CACHE_DIR", str(tmp_path))
    # A grid that is periodic everywhere: an empty result, not written.
    w = reg.chaotic_windows(omega_min=0.5, omega_max=0.52, step=0.01, transient=50, n_periods=64)
    assert w == ()
    assert list(tmp_path.glob("windows-*.json")) == []
    # A diverging grid: DivergenceError, nothing written.
    with pytest.raises(gear_env.DivergenceError):
        reg.chaotic_windows(omega_min=0.001, omega_max=0.001, step=0.01, transient=0, n_periods=64)
    assert list(tmp_path.glob("windows-*.json")) == []
    # A non-empty result is written, and read back from disk.
    key = reg._key("test", ModelParams())
    reg._store(key, ((0.9, 1.0),), {})
    reg._MEMO.pop(key)
    assert len(list(tmp_path.glob("windows-*.json"))) == 1
    assert reg._load(key) == ((0.9, 1.0),)


def test_validate_bad_rows():
    s = np.zeros((4, 14))
    s[1, 3] = np.nan
    s[2, 0] = 1e3
    s[3, 5] = -1000.0001
    assert v.bad_rows(s).tolist() == [False, True, False, True]
