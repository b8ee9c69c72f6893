"""Analysis and CLI of the two-stage train (issue 26, item 4): gear_env/analysis/two_stage.py.

Small N (64 RK4 steps per stage-1 mesh period) and few common periods keep the default
run fast; every check compares with something that does not come from the code under
test (a hand-made state, the single pair's own Lyapunov routine, a linear system's
spectrum, a sweep run alone).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gear_env import cli
from gear_env import dynamics as dyn
from gear_env import train_dynamics as td
from gear_env.analysis import lyapunov as ly
from gear_env.analysis import two_stage as ts
from gear_env.analysis import vibration as vib
from gear_env.params import ModelParams
from gear_env.train_params import TwoStageParams

N = 64  # RK4 steps per stage-1 mesh period in these tests


def strict(text: str):
    return json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict JSON constant {c}"))


def run(capsys, *argv):
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def finite_numbers(obj) -> list[float]:
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return []
    if isinstance(obj, (int, float)):
        return [float(obj)]
    if isinstance(obj, dict):
        return [x for v in obj.values() for x in finite_numbers(v)]
    return [x for v in obj for x in finite_numbers(v)]


# ----------------------------------------------------------------------------------
# The generic Benettin on a map is the single pair's method
# ----------------------------------------------------------------------------------


def test_benettin_map_on_the_mesh_period_map_equals_the_single_pair_lyapunov():
    p = ModelParams()
    omega = 1.19  # chaotic (λ ≈ +0.019)
    ref = ly.lyapunov(p, omega, transient=50, n_periods=150)
    tab = dyn.mesh_tables(p, 256)
    c = p.pack()
    om = np.full(200, omega)
    out = np.empty((1, 14))

    def step(X, k):
        for r in range(X.shape[0]):
            dyn.advance(X[r], om[k : k + 1], c, tab, 256, out)

    lam, final, pts = ly.benettin_map(step, np.zeros(14), 2 * np.pi / om, transient=50, record=3)
    assert ref.exponent > 1e-3
    assert lam[0] == pytest.approx(ref.exponent, rel=1e-12, abs=0)
    assert np.array_equal(final[0], ref.final_state)
    assert np.array_equal(pts[0], ref.points[-3:])


def test_benettin_map_refuses_bad_input():
    with pytest.raises(ValueError, match="`transient`"):
        ly.benettin_map(lambda X, k: None, np.zeros(3), np.ones(4), transient=4)
    with pytest.raises(ValueError, match="`direction`"):
        ly.benettin_map(lambda X, k: None, np.zeros(3), np.ones(4), direction=np.zeros(3))


# ----------------------------------------------------------------------------------
# Poincaré at the common period, regimes
# ----------------------------------------------------------------------------------


def test_poincare_section_is_the_common_period_map():
    p = TwoStageParams()
    sec = ts.poincare_section(p, 1.0, transient=3, n_points=4, steps_per_period=N)
    direct = td.period_map(np.zeros(30), np.full((7, 5), 1.0), params=p, steps_per_period=N)
    assert np.array_equal(sec.points, direct[3:])
    # Every 5th stage-1 mesh period point, not every one (the pitfall of the notes).
    per_mesh = td.mesh_period_map(np.zeros(30), np.full(35, 1.0), params=p, steps_per_period=N)
    assert np.array_equal(sec.points, per_mesh[4::5][3:])


def test_period_one_of_the_train_is_period_one_at_the_common_period():
    # ω = 1.0: a period-1 orbit of the train (measured at N = 64 and 256). Strobed per
    # stage-1 mesh period the same orbit is a ring of 5 distinct points.
    r = ts.classify(None, 1.0, transient=100, n_periods=64, steps_per_period=N)
    assert r.regime == "periodic" and r.period == 1 and r.lyapunov < -1e-3
    sec = ts.poincare_section(None, 1.0, transient=100, n_points=2, steps_per_period=N)
    ring = td.mesh_period_map(sec.points[-1], np.full(5, 1.0), steps_per_period=N)
    mesh = list(ts.MESH_COORDS)
    # Back after one common period (to the settling of 100 periods: measured 1.2e-4) ...
    assert np.max(np.abs(ring[-1, mesh] - sec.points[-1, mesh])) < 1e-3
    # ... through 5 different points on the way (x_a differs by >= 9e-4 between them).
    assert np.min(np.abs(np.diff(ring[:, td.XA]))) > 5e-4
    assert np.ptp(ring[:, td.XB]) > 1e-2


def test_chaotic_train_point_is_chaotic():
    r = ts.classify(None, 1.2, transient=20, n_periods=64, steps_per_period=N)
    assert r.regime == "chaotic" and r.lyapunov > 1e-2


# ----------------------------------------------------------------------------------
# DTE statistics, contact loss
# ----------------------------------------------------------------------------------


def test_dte_statistics_of_a_hand_made_history():
    p = TwoStageParams()  # b_1 = 1, b_2 = 1.25
    x = np.zeros((4, 30))
    x[:, td.XA] = [1.5, 0.5, -1.5, 2.0]  # one apart, one on the back side
    x[:, td.XB] = [1.25 * 1.1, 1.25 * 1.2, 1.25 * 0.9, 1.25 * 1.3]  # one apart (0.9 b_2)
    st = vib.dte_statistics(x, p)
    assert st.contact_loss.tolist() == [0.25, 0.25]
    assert st.back_side.tolist() == [0.25, 0.0]
    assert st.peak_to_peak[0] == pytest.approx(3.5) and st.peak_to_peak[1] == pytest.approx(0.4)
    assert st.mean[1] == pytest.approx(1.125)
    assert st.rms[0] == pytest.approx(np.std([1.5, 0.5, -1.5, 2.0]))


def test_contact_loss_is_zero_without_impacts_and_positive_when_impacting():
    # ω = 0.9 stays in contact on both meshes (x_a > b_1, x_b > b_2 at every RK4 sample);
    # ω = 1.2 is chaotic with mesh 1 apart for about 60 % of the time.
    quiet = vib.order_spectrum(None, 0.9, transient=60, n_periods=4, steps_per_period=N)
    hard = vib.order_spectrum(None, 1.2, transient=60, n_periods=4, steps_per_period=N)
    assert quiet.statistics.contact_loss.tolist() == [0.0, 0.0]
    assert quiet.statistics.back_side.tolist() == [0.0, 0.0]
    assert hard.statistics.contact_loss[0] > 0.2


# ----------------------------------------------------------------------------------
# Order spectrum: a linear, noise-free forced case
# ----------------------------------------------------------------------------------


def test_order_spectrum_of_the_linear_train_has_only_the_mesh_orders():
    # μ = 0, constant stiffness and no contact loss: a linear time-invariant system forced
    # at the two mesh frequencies, so its response has lines at input-shaft orders
    # z1 = 28 (mesh 1) and z1 z3 / z2 = 11.2 (mesh 2) only, and no combination tone.
    p = TwoStageParams()
    p0 = p.replace(stage1=p.stage1.replace(mu=0.0), stage2=p.stage2.replace(mu=0.0))
    sp = vib.order_spectrum(p0, 0.9, transient=100, n_periods=16, steps_per_period=N)
    assert sp.statistics.contact_loss.tolist() == [0.0, 0.0]
    assert sp.orders[1] == pytest.approx(28 / (5 * 16))  # resolution z1 / (q P)
    for mesh, first in ((0, 28.0), (1, 11.2)):
        (o1, a1), (o2, _) = sp.peaks(mesh, 2)
        assert o1 == pytest.approx(first, abs=1e-9)
        assert {round(o1, 6), round(o2, 6)} == {28.0, 11.2}
        tone = sp.amplitude[mesh, np.argmin(np.abs(sp.orders - 16.8))]  # f1 − f2
        assert tone < 1e-5 * a1
    # The same train with contact loss (ω = 0.7) does have the combination tone f1 − f2.
    nl = vib.order_spectrum(p0, 0.7, transient=100, n_periods=16, steps_per_period=N)
    assert nl.statistics.contact_loss[0] > 0.1
    tone = nl.amplitude[0, np.argmin(np.abs(nl.orders - 16.8))]
    assert tone > 1e-2 * nl.peaks(0, 1)[0][1]


def test_spectrum_lines_are_the_gear_orders():
    lines = vib.spectrum_lines(TwoStageParams())
    assert lines["f1 (mesh 1)"] == 28 and lines["f2 (mesh 2)"] == pytest.approx(11.2)
    assert lines["1f1−1f2"] == pytest.approx(16.8) and lines["1f1−2f2"] == pytest.approx(5.6)
    assert lines["intermediate shaft"] == pytest.approx(0.4)
    assert lines["output shaft"] == pytest.approx(28 * 28 / (70 * 61))


# ----------------------------------------------------------------------------------
# Up and down sweeps
# ----------------------------------------------------------------------------------


def test_bifurcation_sweeps_up_and_down_by_continuation():
    grid = [1.0, 1.1, 1.2]
    res = ts.bifurcation(None, grid, transient=3, n_points=2, steps_per_period=N, direction="both")
    assert res.up.shape == res.down.shape == (3, 2, 30) and res.n_diverged == 0
    # The up sweep starts from zero at the lowest ω, the down sweep at the highest.
    low = ts.bifurcation(None, [1.0], transient=3, n_points=2, steps_per_period=N, direction="up")
    high = ts.bifurcation(None, [1.2], transient=3, n_points=2, steps_per_period=N, direction="up")
    assert np.array_equal(res.up[0], low.up[0]) and np.array_equal(res.down[2], high.up[0])
    # Continuation: ω = 1.1 of the up sweep continues from ω = 1.0's end state.
    om = ts.frequencies(TwoStageParams(), 1.1, 0.0, 5, 0)
    cont = td.period_map(res.up[0, -1], om, steps_per_period=N)
    assert np.array_equal(res.up[1], cont[3:])
    assert not np.array_equal(res.up[1], res.down[1])


def test_frequency_response_records_both_directions():
    fr = vib.frequency_response(None, [0.9, 1.2], transient=10, n_periods=1, steps_per_period=N)
    assert set(fr.sweeps) == {"up", "down"}
    for d in ("up", "down"):
        assert fr.sweeps[d]["rms"].shape == (2, 2) and np.all(np.isfinite(fr.sweeps[d]["rms"]))
        assert not fr.diverged[d].any()
    # The down sweep's first value (ω = 1.2) starts from zero: the dense history alone.
    om = ts.frequencies(TwoStageParams(), 1.2, 0.0, 11, 0)
    _, X = vib.dense_history(TwoStageParams(), np.zeros(30), om, N, 1.2, 10)
    alone = vib.dte_statistics(X[1:])
    assert np.array_equal(fr.sweeps["down"]["rms"][1], alone.rms)
    # The single pair as a one-mesh train: one column.
    one = vib.frequency_response(ModelParams(), [0.9, 1.2], transient=10, n_periods=2,
                                steps_per_period=N, direction="up")
    assert set(one.sweeps) == {"up"} and one.sweeps["up"]["rms"].shape == (2, 1)


# ----------------------------------------------------------------------------------
# The CLI
# ----------------------------------------------------------------------------------

SMALL = ["--train", "two-stage", "--steps-per-period", str(N), "--json"]


@pytest.mark.parametrize(
    "argv, keys",
    [
        (["poincare", "--omega", "1.0", "--transient", "2", "--periods", "3"],
         {"omega", "variance", "train", "train_params", "strobe", "points"}),
        (["classify", "--omega", "1.2", "--transient", "5", "--periods", "64"],
         {"regime", "period", "lyapunov", "dispersion", "omega", "variance", "train", "train_params",
          "period_unit"}),
        (["lyapunov", "--omega", "1.2", "--transient", "2", "--periods", "8"],
         {"omega", "variance", "train", "train_params", "exponent", "per_period", "per_common_period",
          "convergence"}),
        (["bifurcation", "--omega-min", "1.0", "--omega-max", "1.2", "--num", "3", "--transient", "2",
          "--points", "2"],
         {"omega", "variance", "train", "train_params", "direction", "strobe", "transient", "points",
          "sweeps", "diverged"}),
        (["frequency-response", "--omega-min", "1.0", "--omega-max", "1.2", "--num", "3",
          "--transient", "2", "--periods", "1"],
         {"omega", "sweeps", "diverged", "transient", "periods", "steps_per_period", "variance", "seed",
          "train", "train_params", "units", "meshes"}),
        (["order-spectrum", "--omega", "1.0", "--transient", "2", "--periods", "4"],
         {"omega", "variance", "train", "train_params", "axis", "resolution", "lines", "peaks",
          "statistics", "orders", "amplitude"}),
        (["contact", "--omega", "1.2", "--transient", "2", "--periods", "2"],
         {"omega", "variance", "train", "train_params", "samples", "meshes", "mean", "rms",
          "peak_to_peak", "contact_loss", "back_side"}),
    ],
)
def test_every_command_runs_the_train_with_json(capsys, argv, keys):
    code, out, err = run(capsys, *argv, *SMALL)
    assert code == 0, err
    data = strict(out)
    assert set(data) == keys
    assert data["train"] == "two-stage" and data["train_params"]["mesh1_periods"] == 5
    nums = finite_numbers(data)
    assert nums and all(math.isfinite(x) for x in nums)


def test_bifurcation_json_has_both_sweeps(capsys):
    code, out, _ = run(capsys, "bifurcation", "--omega-min", "1.0", "--omega-max", "1.2", "--num", "3",
                       "--transient", "2", "--points", "2", *SMALL)
    data = strict(out)
    assert set(data["sweeps"]) == {"up", "down"}
    assert np.array(data["sweeps"]["down"]["x_a"]).shape == (3, 2)


def test_figures_are_written(capsys, tmp_path):
    for argv in (["poincare", "--omega", "1.0", "--transient", "2", "--periods", "3"],
                 ["order-spectrum", "--omega", "1.0", "--transient", "2", "--periods", "4"],
                 ["frequency-response", "--omega-min", "1.0", "--omega-max", "1.2", "--num", "2",
                  "--transient", "1", "--periods", "1"]):
        path = tmp_path / f"{argv[0]}.png"
        code, out, err = run(capsys, *argv, *SMALL, "--out", str(path))
        assert code == 0 and path.stat().st_size > 1000
        assert strict(out)["train"] == "two-stage" and f"wrote {path}" in err


@pytest.mark.parametrize(
    "argv, words",
    [
        (["poincare", "--omega", "1", "--phase23", "0.3"], "`--phase23` is only used with --train two-stage"),
        (["poincare", "--omega", "1", "--train", "two-stage", "--phase23", "nan"], "`--phase23`"),
        (["classify", "--omega", "1", "--train", "two-stage", "--noise", "iid-step"], "`--noise`"),
        (["lyapunov", "--omega", "1", "--train", "two-stage", "--model", "printed"], "`--model`"),
        (["contact", "--omega", "-1", "--train", "two-stage"], "`--omega`"),
        (["frequency-response", "--omega-min", "1.2", "--omega-max", "1.0", "--num", "3",
          "--train", "two-stage"], "`--omega-max`"),
        (["order-spectrum", "--omega", "1", "--train", "two-stage", "--periods", "0"], "`--periods`"),
        (["bifurcation", "--omega-min", "1", "--omega-max", "2", "--num", "3", "--json"], "`--json`"),
        (["order-spectrum", "--omega", "1", "--train", "two-stage", "--out", "x.txt"], "`--out`"),
    ],
)
def test_bad_input_is_one_sentence_exit_2(capsys, argv, words):
    code, out, err = run(capsys, *argv)
    assert code == cli.EXIT_BAD_INPUT and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"gear-env {argv[0]}: error: ")
    assert words in lines[0] and lines[0].endswith(".")


def test_bad_train_choice_is_argparse_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["poincare", "--omega", "1", "--train", "three"])
    assert e.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


@pytest.mark.parametrize("command, counts, period", [("poincare", ["--periods", "2"], 5),
                                                     ("classify", ["--periods", "64"], 5),
                                                     ("lyapunov", ["--periods", "2"], 5),
                                                     ("contact", ["--periods", "2"], 1)])
def test_diverging_train_run_exits_3_with_one_line(capsys, command, counts, period):
    # ω = 0.001 with 64 steps: h = 98 in τ, far beyond RK4's stability. The strobed maps name
    # the first bad common period by its last stage-1 mesh period (5); the dense history of
    # `contact` sees every step, so it names stage-1 mesh period 1 itself.
    code, out, err = run(capsys, command, "--omega", "0.001", "--transient", "0", *counts, *SMALL)
    assert code == cli.EXIT_DIVERGED and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and f"diverged at period {period}:" in lines[0] and "too coarse" in lines[0]


# ----------------------------------------------------------------------------------
# The findings page
# ----------------------------------------------------------------------------------


def test_reproduce_two_stage_quick_writes_the_page_and_resumes(capsys, tmp_path):
    out = tmp_path / "page"
    code, stdout, err = run(capsys, "reproduce-two-stage", "--out", str(out), "--quick", "--no-progress")
    assert code == 0, err
    text = (out / "README.md").read_text()
    for head in ("## (a) The chaos onset", "## (b) Regimes", "## (c) What the assembly phase"):
        assert head in text
    figures = sorted(p.name for p in out.glob("*.png"))
    assert {"lyapunov.png", "bifurcation.png", "frequency_response.png",
            "phase23_regimes.png"} <= set(figures)
    for name in figures:
        assert f"]({name})" in text
    data = json.loads((out / "findings.json").read_text())
    # The onset table's numbers are the computed ones.
    o = data["onsets"]["train 0"]["omega_lyapunov"]
    assert (f"| {o:.3f} |" in text) if o is not None else ("| none |" in text)
    timing = json.loads((out / "cache" / "timing.json").read_text())
    n_blocks = len(timing)
    # A rerun computes nothing: every block comes from the cache.
    code, _, _ = run(capsys, "reproduce-two-stage", "--out", str(out), "--quick", "--no-progress")
    assert code == 0
    assert f"read {n_blocks} of them from the cache" in (out / "README.md").read_text()


def test_vibration_commands_run_the_single_pair_as_one_mesh(capsys):
    code, out, err = run(capsys, "contact", "--omega", "1.2", "--transient", "20", "--periods", "10",
                         "--steps-per-period", str(N), "--json")
    assert code == 0, err
    data = strict(out)
    assert data["train"] == "single" and data["model"] == "default"
    assert len(data["contact_loss"]) == 1 and 0.0 < data["contact_loss"][0] < 1.0
    # The same shares from the single pair's own kernel, counted by hand.
    om = np.full(30, 1.2)
    x = dyn.period_map(np.zeros(14), om[:20], steps_per_period=N, record=1)[-1]
    _, X = dyn.time_history(x, om[20:], steps_per_period=N)
    assert data["contact_loss"][0] == pytest.approx(np.mean(np.abs(X[1:, dyn.X13]) < 1.0), abs=0)
