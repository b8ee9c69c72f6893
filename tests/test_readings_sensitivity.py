"""The sensitivity study's logic (issue 13), on a swapped-in evaluator (no integration)."""

import numpy as np

from gear_env.analysis import sensitivity as sens
from gear_env.analysis.reproduce import PAPER_OMEGAS, PAPER_ONSET, PAPER_VARIANCES, _agrees_regime

CALLS = []


def fake_evaluate(reading, omegas, variance, s):
    """λ rises through 1e-3 at ω* = 1.0693 − 2·variance (falls with variance); D at 1.2."""
    CALLS.append((reading, omegas, variance))
    w = np.array(omegas)
    star = 1.0693 - 2.0 * variance if reading.coupling == "linear" else 1.1833
    lam = tuple(float(x) for x in np.where(w > star, 0.01, -0.0028))
    disp = tuple(float(x) for x in np.where(w > 1.2, 0.05, 0.001))
    reg = tuple("chaotic" if x > 0 else "periodic" for x in lam)
    return sens.Sweep(tuple(omegas), lam, disp, reg, 0.5)


def test_onset_is_refined_to_the_fine_grid_and_the_study_picks_the_closest_reading():
    CALLS.clear()
    study = sens.sensitivity_study(PAPER_VARIANCES, [w for w, _ in PAPER_OMEGAS], PAPER_ONSET,
                                   PAPER_OMEGAS, _agrees_regime, evaluate=fake_evaluate)
    assert len(study.readings) == 12 and study.readings[0].reading == sens.Reading()
    by = {r.reading: r for r in study.readings}
    lin = by[sens.Reading(coupling="linear")]
    # First 0.001 grid point above 1.0693 is 1.070; the default's above 1.1833 is 1.184.
    assert lin.onset_det.omega == 1.07
    assert by[sens.Reading()].onset_det.omega == 1.184
    assert lin.onsets[(0.0522, "lyapunov")].omega == 0.965  # 1.0693 − 0.1044 → 0.965
    assert lin.onsets[(0.0522, "dispersion")].omega == 1.201
    # The closest reading is one with the linear coupling (onset within 0.001 of 1.069).
    assert study.closest.coupling == "linear"
    # Noise rows: two models on the default and two on the closest reading.
    assert [r.reading.noise for r in study.noise_rows] == ["iid-step", "ou"] * 2
    assert study.noise_rows[1].reading.noise_tau == sens.OU_TAU
    assert study.compute_seconds == 0.5 * len(CALLS)
    cells = sens.claim_cells(lin, PAPER_ONSET, PAPER_OMEGAS, _agrees_regime, lin)
    assert cells[0] == ("1.070", True)
    assert cells[4] == ("yes", True)  # λ onset falls: 1.070 > 1.069 > 1.059 > 0.965
    assert cells[8] == ("no", False)  # D onset: 1.201 at every variance


def test_criterion_firing_at_the_scan_start_is_no_onset():
    sw = sens.Sweep((0.8, 0.84, 0.88), (0.01, 0.01, 0.01), (0.1, 0.1, 0.1), ("chaotic",) * 3)
    o = sens.find_onset(sens.Reading(), sw, 0.0522, "dispersion", (0.008, 0.001), sens.FULL,
                        fake_evaluate)
    assert o.at_start and o.omega == 0.8
    assert not sens._onset_ok(o, 0.8, 0.025)
    assert sens._fmt_onset(o) == "≤0.80"
    assert not sens.falling([1.1, None, 0.9]) and sens.falling([1.1, 1.0, 0.9])


def test_evaluate_caches_atomically_and_reuses(tmp_path, monkeypatch):
    monkeypatch.setenv("GEAR_ENV_CACHE_DIR", str(tmp_path))
    s = sens.Settings(transient=10, n_periods=64, steps_per_period=16)
    a = sens.evaluate(sens.Reading(friction="eta"), (1.0, 1.1), 0.0, s)
    files = list((tmp_path / "sensitivity").glob("*.json"))
    assert len(files) == 1 and not list((tmp_path / "sensitivity").glob("*.tmp"))
    b = sens.evaluate(sens.Reading(friction="eta"), (1.0, 1.1), 0.0, s)
    assert a == b  # read back, seconds included
    # Variance 0 draws no noise: every noise model shares the deterministic record.
    c = sens.evaluate(sens.Reading(friction="eta", noise="ou", noise_tau=28.0), (1.0, 1.1), 0.0, s)
    assert c == a and len(list((tmp_path / "sensitivity").glob("*.json"))) == 1
