"""How much the Sensing split's observation allows: controllers against the sensor noise.

    python benchmarks/sensing_observability.py [--episodes 10]
        [--out docs/results/sensing_observability.json] [--table]

The Sensing split observes only x13, with sensor noise σ (0.02 on the train split, 0.04
on the test split). Its feasibility rule was met with ``lqr``, which reads the true
14-state and so never sees the sensor. This script asks what the observation itself
allows, on ``gear_env/Sensing-test-small-v1`` with σ from 0 to the split's 0.04:

- ``lqr`` (model + true state): the split's ceiling, blind to σ;
- ``lqr-ekf`` (model + observation): the same law on an extended-Kalman-filter estimate
  of the 14-state from the x13 readings, the model-based best a controller that reads
  the observation can do here (the separation principle's LQG);
- ``ogy-delay`` (observation only): the data-driven OGY in x13's delay coordinates;
- ``lqr-p12``, ``lqr-ekf-p12``: ``lqr`` and ``lqr-ekf`` designed on a period-12 orbit,
  the orbit of the lowest LQG floor below (``lqr``'s design tries periods 1-8).

It also prints the filter's estimate error ‖x̂ − x‖ (median and 90th percentile over steps
100-200 of a run with random actions, seed 3), against ``lqr``'s neighbourhood radius
0.05: where the error is as large as the radius, no estimate of the state tells whether
the orbit is near. Each agent is scored by ``agents.evaluate.evaluate`` (the closed-loop
judge) over ``--episodes`` episodes from the split's eval seed.

Last, the LQG floor (``agents.controllers.lqr_ekf.lqg_floor``): for every distinct
unstable orbit that ``gear_env.analysis.upo.periodic_orbits`` finds at ω0 = 1.2 (periods
1-12, from 4,000 periods of the uncontrolled motion; ``lqr``'s own design tries 1-8 of
2,000), the least RMS action with which a controller that reads this observation holds
the linearised orbit in the stationary regime with these gains (the Kalman filter and
the minimum-energy gains, the LQG optimum), from the true state and at each σ, the same
at the orbit's costliest phase, and the σ at which it reaches the band (RMS action 1).
The results file is written atomically
after every cell and a rerun skips the cells it already holds (resume after a kill).
"""

from __future__ import annotations

import sys

import numpy as np
from _results import (
    parse_results_args,
    read_results,
    results_parser,
    resumed,
    score_cell,
    table,
    write_atomic,
)

ENV_ID = "gear_env/Sensing-test-small-v1"
SIGMAS = (0.0, 0.005, 0.01, 0.02, 0.04)
AGENTS = ("lqr", "lqr-ekf", "ogy-delay", "lqr-p12", "lqr-ekf-p12")
# the agents.evaluate spec and options of each: "-p12" designs on a period-12 orbit
# (periods=(12,)), the lowest LQG floor found (period 12a), which lqr's 1-8 never try
SPECS = {"lqr-p12": ("lqr", {"periods": (12,)}), "lqr-ekf-p12": ("lqr-ekf", {"periods": (12,)})}
# the split's ω0, where lqr's orbits are designed
OMEGA0 = 1.2
# the filter's error run: random actions for ERROR_STEPS steps, error over the last half
ERROR_STEPS, ERROR_SEED = 200, 3
# the orbits floored: periods 1-12, found from FLOOR_SEEDS close returns each of a
# FLOOR_POINTS-period trajectory (lqr's design: periods 1-8, 8 of 2,000)
FLOOR_PERIODS, FLOOR_POINTS, FLOOR_SEEDS = tuple(range(1, 13)), 4000, 24


def _label(sigma: float) -> str:
    return f"σ = {sigma:g}" + (" (the split's)" if sigma == 0.04 else "")


def filter_error(sigma: float) -> dict:
    """Median and 90th percentile of lqr-ekf's ‖x̂ − x‖ over the second half of a random run."""
    from agents.controllers.lqr_ekf import estimate_errors
    from agents.envs import make_env

    env = make_env(ENV_ID, {"sensor_noise": sigma})
    errors = estimate_errors(env, steps=ERROR_STEPS, seed=ERROR_SEED, action_seed=ERROR_SEED)
    tail = errors[ERROR_STEPS // 2:]
    return {"median": float(np.median(tail)), "p90": float(np.percentile(tail, 90))}


def floor_cells(data: dict, path: str) -> None:
    """The LQG floor of every orbit found at ω0 (periods 1-12), at each σ and from the state.

    ``upo.periodic_orbits`` lists the distinct unstable orbits near the uncontrolled
    trajectory after the env's warm-up (``FLOOR_POINTS`` periods, ``FLOOR_SEEDS`` close
    returns per period), more than ``lqr``'s design tries. For each: |μ|, the reach (the
    trajectory's share inside ``lqr``'s radius with its kick in the band,
    ``orbit_design``), which of the agents is designed on it, and the floor with the LQR
    gains of weight 1 (``_lqr_gains``), from the true state and at each σ, its
    costliest phase beside it, and the σ at which it reaches the band.
    """
    from agents.controllers import ogy_design
    from agents.controllers.base import EnvInfo
    from agents.controllers.lqr_ekf import X13, lqg_floor
    from agents.controllers.privileged import _lqr_gains, orbit_design
    from agents.envs import make_env
    from gear_env import dynamics as dyn
    from gear_env.analysis import upo

    info = EnvInfo.from_env(make_env(ENV_ID, {}))
    data.pop("lqg_floor", None)  # the floor of lqr's orbits only (before 2026-12-25)
    floors = data.setdefault("orbits", {})
    if floors and all("edge" in f for f in floors.values()):
        return
    n = info.steps_per_period
    orbits = upo.periodic_orbits(OMEGA0, periods=FLOOR_PERIODS, params=info.params,
                                 steps_per_period=n, transient=info.warmup_periods,
                                 n_points=FLOOR_POINTS, candidates=FLOOR_SEEDS)
    traj = dyn.period_map(np.zeros(dyn.N_STATE), np.full(info.warmup_periods + FLOOR_POINTS, OMEGA0),
                          params=info.params, steps_per_period=n, record=FLOOR_POINTS)
    designs = {"lqr, lqr-ekf": ogy_design(info, OMEGA0).orbit,
               "lqr-p12, lqr-ekf-p12": ogy_design(info, OMEGA0, **SPECS["lqr-p12"][1]).orbit}
    counts: dict[int, int] = {}
    for orbit in orbits:
        counts[orbit.period] = counts.get(orbit.period, 0) + 1
        name = f"period {orbit.period}{'abcdefghijklmnopqrstuvwxyz'[counts[orbit.period] - 1]}"
        if "edge" in floors.get(name, {}):
            continue
        design, _ = orbit_design(info, orbit, OMEGA0, traj)
        dist = np.linalg.norm(traj[:, None, :] - orbit.points[None], axis=2).min()
        cell = {"period": orbit.period, "multiplier": float(np.max(np.abs(orbit.multipliers))),
                "reach": design.reach, "min_distance": float(dist),
                "used_by": [k for k, o in designs.items() if upo.same_orbit(orbit, o)],
                "sigmas": {}}
        try:
            gains = _lqr_gains(orbit, design.b_action, 1.0)

            def floor(sigma, gains=gains, design=design, orbit=orbit, observe=X13):
                return lqg_floor(orbit, design.b_action, gains, observe=observe,
                                 process_variance=info.fixed_variance(), sensor_noise=sigma)

            cell["true_state"] = _floor_record(floor(0.0, observe=None))
            for sigma in SIGMAS:
                cell["sigmas"][_label(sigma)] = {"sigma": sigma, **_floor_record(floor(sigma))}
        except ValueError as err:  # the gains do not stabilise this orbit's linearisation
            cell.update(true_state=None, sigmas={}, edge=None, unstabilised=str(err))
            floors[name] = cell
            write_atomic(path, data)
            continue
        lo, hi = min(SIGMAS), max(SIGMAS)  # the σ where the floor's RMS action is the band's 1
        at_lo, at_hi = (cell["sigmas"][_label(x)]["rms_action"] for x in (lo, hi))  # computed above
        if at_lo >= 1.0 or at_hi <= 1.0:
            edge = lo if at_lo >= 1.0 else None
        else:
            while hi - lo > 1e-4:
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if floor(mid).rms_action < 1.0 else (lo, mid)
            edge = 0.5 * (lo + hi)
        cell["edge"] = edge
        floors[name] = cell
        write_atomic(path, data)


def _floor_record(f) -> dict:
    return {"rms_action": f.rms_action, "peak_rms_action": f.peak_rms_action,
            "rms_deviation": f.rms_deviation, "rms_error": f.rms_error}


def floor_table(data: dict) -> str:
    """The LQG floor per orbit found and σ as Markdown tables."""
    floors = data.get("orbits", {})
    lines = ["| orbit | |μ| | reach | closest approach | designed on by | RMS action from the state | "
             + " | ".join(f"σ = {s:g}" for s in SIGMAS) + " | σ at RMS action 1 |",
             "|---|---|---|---|---|---|" + "---|" * len(SIGMAS) + "---|"]
    for name, f in floors.items():
        head = (f"| {name} | {f['multiplier']:.3g} | {f['reach']:.3f} | {f['min_distance']:.3f} | "
                f"{', '.join(f['used_by']) or '–'} | ")
        if f.get("unstabilised"):
            lines.append(head + " | ".join(["LQR gains do not stabilise"] + [""] * len(SIGMAS)) + " | |")
            continue
        at = [f["sigmas"][_label(s)] for s in SIGMAS]
        cells = [f"{c['rms_action']:.3f} (peak {c['peak_rms_action']:.2f})" for c in at]
        edge = ("> the grid's 0.04" if f["edge"] is None
                else "already at 0" if f["edge"] == 0.0 else f"{f['edge']:.4f}")
        lines.append(head + f"{f['true_state']['rms_action']:.3f} | " + " | ".join(cells) + f" | {edge} |")
    return "\n".join(lines)


def error_table(data: dict) -> str:
    """The filter's estimate error per σ as a Markdown table."""
    lines = ["| σ | median ‖x̂ − x‖ | 90th percentile |", "|---|---|---|"]
    for key, e in data.get("filter_error", {}).items():
        lines.append(f"| {key} | {e['median']:.4f} | {e['p90']:.4f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    """Entry point."""
    p = results_parser("sensing_observability.py", __doc__, "docs/results/sensing_observability.json")
    p.add_argument("--agents", nargs="+", default=list(AGENTS), choices=AGENTS)
    args = parse_results_args(p, argv)
    if args.table:
        data = read_results(p, args.out)
        print(f"Closed-loop regular fraction (mean effort) on {ENV_ID} at sensor noise σ, "
              f"{data['episodes']} episodes from seed {data['seed']} "
              f"(python benchmarks/sensing_observability.py):\n")
        print(table(data))
        print(f"\nlqr-ekf's estimate error (random actions, seed {ERROR_SEED}, steps "
              f"{ERROR_STEPS // 2}-{ERROR_STEPS}; lqr's radius 0.05):\n")
        print(error_table(data))
        print("\nThe LQG floor: the least RMS action that holds each orbit found at "
              f"ω0 = {OMEGA0:g}, linearised, from the true state and from this observation "
              "(Kalman filter and minimum-energy gains); in brackets the costliest phase's:\n")
        print(floor_table(data))
        return 0

    from agents.evaluate import parse_agent
    from gear_env import suite

    seed = suite.get(ENV_ID).eval_seed
    data = resumed(args.out, {"env_id": ENV_ID, "seed": seed, "episodes": args.episodes,
                              "cells": {}, "filter_error": {}}, "episodes", "seed")
    for sigma in SIGMAS:
        label = _label(sigma)
        if label not in data["filter_error"]:
            data["filter_error"][label] = filter_error(sigma)
            write_atomic(args.out, data)
        for agent in args.agents:
            key = f"{label} | {agent}"
            if key in data["cells"]:
                continue
            spec, options = SPECS.get(agent, (agent, {}))
            score_cell(data, args.out, label, ENV_ID, {"sensor_noise": sigma}, agent,
                       lambda env, spec=spec, options=options: parse_agent(spec, env, **options))
    floor_cells(data, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
