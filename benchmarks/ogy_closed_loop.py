"""OGY in the closed loop: capture, closed-loop Lyapunov exponent and effort (issue 9).

    python benchmarks/ogy_closed_loop.py [--episodes 10] [--seed S] [--variances 0 ...]
        [--control frequency] [--max-detuning 0.05] [--starts 40] [--out results.json]

For each variance, ``--episodes`` held-out episodes (``env.reset(seed=S + i)``, S =
``agents.envs.HELD_OUT_SEED``) of ``gear_env/HelicalGear-v0`` at ω0 = 1.2, control
"frequency" (``--control``, ``--max-detuning`` change the env), are run under
:class:`agents.controllers.OGY`. Alongside each, a twin env
(a deep copy at the episode start, so the same Δω stream) starts
``d0`` away along (1, .., 1)/√14 and is stepped by its own OGY acting on its own
state. After every mesh period the separation d is measured over the 14 states,
log(d/d0) is accumulated and the twin is pulled back to d0 along the separation
(Benettin). The closed-loop exponent is Σ log(d/d0) / Σ 2π/Ω_k, per unit τ, over the
whole episode (capture included). The twin is the official judge's,
``agents.evaluation.judge.ClosedLoopTwin`` (d0 = its ``CLOSED_LOOP_D0``).

Also reported per variance: capture rate and times (capture: the first step from which
the state stays within OGY's radius of the orbit 32 steps in a row, the env's
dispersion window; "held@end": so in the last 32 steps), the fraction of steps with a
kick, ``mean_effort`` (mean of ``info["effort"]``, as ``agents.evaluate``)
and, from ``agents.evaluate.evaluate``, static-detuning's mean_effort and the ratio.

At variance 0 the env is deterministic (the seed only drives the noise), so all
episodes are the same; ``--starts`` more runs start from different points of the
attractor (k ∈ [0, 200) extra uncontrolled steps after the warm-up, k from a seeded
generator) to give a distribution of capture times.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np

CAPTURE_RUN = 32  # the env's dispersion window


def _capture_step(inside: np.ndarray) -> int | None:
    run = 0
    for k, on in enumerate(inside):
        run = run + 1 if on else 0
        if run == CAPTURE_RUN:
            return k - CAPTURE_RUN + 1
    return None


def run_closed_loop(env, info, seed: int, *, pre_steps: int = 0, **ogy) -> dict:
    """One OGY episode with its twin; returns the episode's figures."""
    from agents.controllers import OGY
    from agents.evaluation.judge import ClosedLoopTwin

    u = env.unwrapped
    obs, _ = env.reset(seed=seed)
    for _ in range(pre_steps):  # extra uncontrolled periods: another start on the attractor
        obs, *_ = env.step(info.neutral_action())
    ctrl = OGY(info, env=env, **ogy)
    # The official closed-loop judge's twin (agents.evaluate): same Δω stream, started
    # CLOSED_LOOP_D0 away, stepped by its own OGY on its own state, renormalised.
    twin = ClosedLoopTwin(env, ctrl)
    steps = info.episode_steps - pre_steps
    active, inside, efforts, disps = [], [], [], []
    for _ in range(steps):
        a, _ = ctrl.predict(obs)
        a_t, _ = twin.agent.predict(twin.obs)
        obs, _, term, _, inf = env.step(a)
        if term:
            return {"diverged": True}
        twin.step(a_t, u.get_state(), float(np.sum(2.0 * math.pi / np.asarray(inf["mesh_frequencies"]))))
        if not twin.ok:
            return {"diverged": True}
        active.append(ctrl.active)
        inside.append(ctrl.distance <= ctrl.radius)
        efforts.append(float(inf["effort"]))
        disps.append(float(inf["dispersion"]))
    active, inside = np.array(active), np.array(inside)
    return {
        "diverged": False,
        "lyapunov": twin.exponent,
        "capture": _capture_step(inside),
        "active_fraction": float(active.mean()),
        "effort": float(np.mean(efforts)),
        "held_at_end": bool(inside[-CAPTURE_RUN:].all()),
        "dispersion_end": disps[-1],
    }


def _interval(x) -> str:
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return "-"
    if x.size == 1:
        return f"{x[0]:.3g}"
    half = 1.96 * x.std(ddof=1) / math.sqrt(x.size)
    return f"{x.mean():.3g} ± {half:.2g}"


def main(argv=None) -> int:
    """Entry point."""
    from agents.envs import HELD_OUT_SEED

    p = argparse.ArgumentParser(prog="python benchmarks/ogy_closed_loop.py",
                                description=__doc__.split("\n")[0])
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=HELD_OUT_SEED)
    p.add_argument("--variances", type=float, nargs="+", default=[0.0, 0.000522, 0.00522])
    p.add_argument("--omega0", type=float, default=1.2)
    p.add_argument("--control", default="frequency", choices=["frequency", "damping"])
    p.add_argument("--max-detuning", type=float, default=0.05, help="the env's band (0.05)")
    p.add_argument("--law", default="ogy", choices=["ogy", "lqr"], help="OGY's law")
    p.add_argument("--radius", type=float, default=None, help="OGY's radius (its default)")
    p.add_argument("--weight", type=float, default=1.0, help="action weight of law lqr")
    p.add_argument("--starts", type=int, default=40,
                   help="extra variance-0 runs from other points of the attractor")
    p.add_argument("--no-static", action="store_true", help="skip static-detuning")
    p.add_argument("--out", default=None, help="write the figures as JSON (atomically)")
    args = p.parse_args(argv)

    import gymnasium as gym

    import gear_env  # noqa: F401  (registers the env)
    from agents.controllers import OGY, OGY_RADIUS, EnvInfo, ogy_design
    from agents.evaluate import evaluate

    results = {"omega0": args.omega0, "seed": args.seed, "episodes": args.episodes,
               "control": args.control, "max_detuning": args.max_detuning, "rows": []}
    t0 = time.perf_counter()
    kw = {"omega0": args.omega0, "control": args.control, "max_detuning": args.max_detuning}
    env0 = gym.make("gear_env/HelicalGear-v0", variance=0.0, **kw)
    ogy = {"law": args.law, "radius": args.radius or OGY_RADIUS, "weight": args.weight}
    results["ogy"] = ogy
    design = ogy_design(EnvInfo.from_env(env0), args.omega0, radius=ogy["radius"])
    o = design.orbit
    t_design = time.perf_counter() - t0
    results["orbit"] = {
        "period": o.period, "residual": o.residual,
        "unstable_multipliers": [str(m) for m in o.unstable_multipliers],
        "next_multiplier_modulus": float(abs(o.multipliers[o.n_unstable])),
        "reach": design.reach, "rejected": [list(r) for r in design.rejected],
        "points_x13_x14": o.points[:, 12:14].tolist(), "design_seconds": t_design,
    }
    print(f"orbit: period {o.period}, residual {o.residual:.2e}, unstable multipliers "
          f"{np.round(o.unstable_multipliers, 4)}, next |mu| {abs(o.multipliers[o.n_unstable]):.4f}, "
          f"reach {design.reach:.3f}; rejected (p, min kick, reach) {design.rejected}; "
          f"design {t_design:.1f} s (incl. numba load)")

    print(f"{'variance':>9} | {'captured':>8} | {'capture step':>14} | {'held@end':>8} | "
          f"{'λ<0':>5} | {'closed-loop λ':>16} | {'active':>6} | {'effort':>9} | "
          f"{'static eff.':>11} | {'ratio':>7} | {'evaluate λ<0':>12}")
    for var in args.variances:
        env = gym.make("gear_env/HelicalGear-v0", variance=var, **kw)
        info = EnvInfo.from_env(env)
        eps = [run_closed_loop(env, info, args.seed + i, **ogy) for i in range(args.episodes)]
        ok = [e for e in eps if not e["diverged"]]
        lams = [e["lyapunov"] for e in ok]
        caps = [e["capture"] for e in ok if e["capture"] is not None]
        effort = float(np.mean([e["effort"] for e in ok])) if ok else math.nan
        static = None
        if not args.no_static:
            static = evaluate("static-detuning", env=env, episodes=args.episodes, seed=args.seed)
        ogy_eval = evaluate(OGY(info, env=env, **ogy), env=env, episodes=args.episodes,
                            seed=args.seed)
        s_eff = static.mean_effort if static is not None else math.nan
        row = {
            "variance": var,
            "capture_rate": len(caps) / len(eps),
            "capture_steps": caps,
            "held_at_end": float(np.mean([e["held_at_end"] for e in ok])) if ok else 0.0,
            "closed_loop_negative_fraction": float(np.mean([x < 0 for x in lams])) if ok else 0.0,
            "closed_loop_lyapunov": lams,
            "active_fraction": float(np.mean([e["active_fraction"] for e in ok])) if ok else 0.0,
            "mean_effort": effort,
            "static_mean_effort": s_eff,
            "static_regular_fraction": static.regular_fraction if static is not None else None,
            "effort_ratio": effort / s_eff if s_eff else None,
            "evaluate_regular_fraction": ogy_eval.regular_fraction,
            "evaluate_mean_effort": ogy_eval.mean_effort,
            "diverged": len(eps) - len(ok),
        }
        results["rows"].append(row)
        ratio = f"{row['effort_ratio']:.3f}" if row["effort_ratio"] is not None else "-"
        print(f"{var:>9g} | {len(caps):>3}/{len(eps):<4} | {_interval(caps):>14} | "
              f"{row['held_at_end']:>8.2f} | {row['closed_loop_negative_fraction']:>5.2f} | "
              f"{_interval(lams):>16} | {row['active_fraction']:>6.3f} | {effort:>9.3g} | "
              f"{s_eff:>11.3g} | {ratio:>7} | {ogy_eval.regular_fraction:>12.2f}")
        env.close()

    if args.starts:
        rng = np.random.default_rng(2026)
        info = EnvInfo.from_env(env0)
        pre = rng.integers(0, 200, size=args.starts)
        runs = [run_closed_loop(env0, info, args.seed, pre_steps=int(k), **ogy) for k in pre]
        caps = np.array([r["capture"] if r["capture"] is not None else -1 for r in runs])
        got = caps[caps >= 0]
        neg = np.mean([r["lyapunov"] < 0 for r in runs if not r["diverged"]])
        results["attractor_starts"] = {"pre_steps": pre.tolist(), "capture_steps": caps.tolist(),
                                       "closed_loop_negative_fraction": float(neg)}
        q = np.quantile(got, [0.1, 0.5, 0.9]) if got.size else [math.nan] * 3
        print(f"variance 0, {args.starts} starts on the attractor: captured {got.size}/{args.starts}"
              f" (within the episode's {info.episode_steps} - k steps), capture step "
              f"10/50/90 % = {q[0]:.0f}/{q[1]:.0f}/{q[2]:.0f}, max {got.max() if got.size else '-'}, "
              f"closed-loop λ<0 in {neg:.2f}")
    print(f"total {time.perf_counter() - t0:.1f} s")
    if args.out:
        tmp = f"{args.out}.tmp"
        with open(tmp, "w") as fh:
            json.dump(results, fh, indent=1)
        os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
