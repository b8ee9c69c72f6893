"""The documented accuracy of the env's default steps_per_period=128 against 256."""

from __future__ import annotations

import numpy as np

from gear_env import dynamics as dyn
from gear_env.analysis.indicators import best_period
from gear_env.params import ModelParams


def _points(omegas, n_steps, *, record):
    p = ModelParams()
    om = np.tile(np.asarray(omegas)[:, None], (1, record[0]))
    return dyn.period_map_batch(np.zeros((len(omegas), 14)), om, p.pack(),
                                dyn.mesh_tables(p, n_steps), n_steps, record=record[1])


def test_poincare_points_128_vs_256_at_periodic_omega():
    # HelicalGearEnv docstring: 9.4e-7 after 200 periods at ω = 0.85 (measured once).
    a = _points([0.85], 128, record=(200, 200))[0]
    b = _points([0.85], 256, record=(200, 200))[0]
    assert np.abs(a[-1, 12:14] - b[-1, 12:14]).max() < 2e-6
    assert np.abs(a - b).max() < 3e-5


def test_best_period_128_vs_256_agrees_over_the_paper_sweep():
    # HelicalGearEnv docstring: 115 of 115 grid points agree (measured once); the
    # test allows the chaotic points, where nearby trajectories separate, to differ.
    ws = np.round(np.arange(0.46, 1.6001, 0.01), 2)
    a = _points(ws, 128, record=(600, 64))
    b = _points(ws, 256, record=(600, 64))
    pa = [best_period(x[:, 12:14]) for x in a]
    pb = [best_period(x[:, 12:14]) for x in b]
    agree = sum(x == y for x, y in zip(pa, pb, strict=True))
    assert agree >= 0.95 * len(ws), agree
