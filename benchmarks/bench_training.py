"""Training throughput of every learned agent's shipped entry, against SB3's PPO and the raw env.

    python benchmarks/bench_training.py [--env gear_env/Fixed-train-small-v1]
        [--agents ppo,ppo@sbx,sac-obs,...] [--steps 16384] [--json out.json]

One run measures, one after the other on the same machine state:

- ``raw-env``: the raw native vector env (``HelicalGearVectorEnv.step`` with random
  actions, resets included) at the shipped PPO entry's ``n_envs``, with the training
  reward of ``ppo.yml`` (``reward="lyapunov"``, whose twin doubles the kernel work) and
  with the env's own;
- each learned agent of ``agents.learning.learned.LEARNED`` with its shipped entry
  (``agents/learning/hyperparams/<name>.yml`` and ``<name>.train.yml`` for ``--env``),
  trained by ``agents.teaching.train_agent`` as ``train.py`` trains it, on SB3 (the
  ``sac`` row too, whose shipped backend is SBX: that is the ``sac@sbx`` row);
- ``ppo@sbx``, ``sac@sbx``, ``sac-obs@sbx``, ``td3-obs@sbx`` and ``sac-obs-economy@sbx``:
  the same entries on SBX (JAX; the extra ``gear-env[sbx]``, ``pip install sbx-rl``); all
  but the first are the backend their ``.train.yml`` ships, so these rows are what ``train.py`` runs. The
  off-policy entries map key for key.
  PPO's maps but for its policy's activation: torch's ``nn.ReLU`` becomes JAX's
  ``jax.nn.relu`` and SB3's default ``ortho_init=True`` is passed on; what does not
  map is printed (:data:`SBX_PPO_UNMAPPED`);
- ``ppo@pre-17`` and ``sac@pre-17``: the PPO and SAC entries before issue 17 (16 envs,
  128-step rollouts, 10 epochs of 256, the Python ``LyapunovReward`` wrapper; SAC on 4
  envs with one gradient step per vector step), and issue 17's two targets on them;
- ``ppo`` once more at the end, so the drift of the machine over the run shows.

Every RL figure is a window of one ``model.learn`` call of the shipped entry (rollouts,
updates, the entry's EvalCallback and CheckpointCallback at their own periods, no
TensorBoard, no progress bar): the call runs a warm-up of env-steps first (two rollouts
and their updates on-policy; ``learning_starts`` and eight vector steps of updates
off-policy), and the window runs from the first rollout after it to the end, ``--steps``
env-steps. **Compilation is excluded** that way: numba's cached kernels load, torch's
first calls and JAX's jit (which compiles again for every new SBX model, so a separate
warm-up run would not keep it out) all fall in the warm-up. Work a method does before
``model.learn`` is outside the figure: ``rlpd-ogy``'s demonstrations, ``ppo-orbit``'s
orbit search, ``ogy-delay+ppo``'s base design. ``bc-ogy``, ``dagger-ogy`` and
``dagger-lqr`` run no RL loop: their env-steps are the labelled samples (the teacher's
rollouts for BC, DAgger's rounds) and their wall time is the whole of
``train_imitation``'s rollouts and ``imitation`` BC fits, after an untimed warm-up run
(torch compiles nothing), so their env-steps/s is labelled samples per second of
everything they do. They need the ``imitation`` library and are skipped with a line
when it is absent, as SBX and sb3-contrib (``ppo_lstm``) are.

Torch trains on 1 thread (``train``'s default); JAX uses XLA's own thread pool, not
pinned. ``uptime``'s load is printed before and after, and per row: on a shared machine
the absolute figures move with it, the ratios of one run much less. ``--json`` is
rewritten atomically after every row, so a killed run leaves the rows it finished; a
rerun measures everything again (the figures of one run are only comparable with each
other).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from agents.learning.learned import LEARNED, describe_record, learned_record  # noqa: E402

DEFAULT_ENV = "gear_env/Fixed-train-small-v1"
#: The fewest env-steps of a timed run: one rollout of the shipped PPO entry (256 x 16),
#: twice an off-policy entry's ``learning_starts`` (2048), so every row updates.
MIN_STEPS = 4096
DEFAULT_STEPS = 16_384  # docs/SPEED.md: ~10 min for every row on a loaded 2-core box
RAW = "raw-env"
REFERENCE = "ppo"  # SB3's PPO with the shipped entry: the ratio column's denominator
PRE17 = ("ppo@pre-17", "sac@pre-17")
#: SBX rows: PPO beside SB3's, and every entry whose shipped backend is SBX (its ``.train.yml``
#: says ``backend: sbx``), so the backend ``train.py`` uses is measured too.
SBX_ROWS = ("ppo@sbx", "sac@sbx", "sac-obs@sbx", "td3-obs@sbx", "sac-obs-economy@sbx")
#: Every row ``--agents`` can name, in the order a run measures them.
ROWS = (RAW, REFERENCE, "ppo@sbx", "ppo@pre-17", *[a for a in LEARNED if a != REFERENCE],
        "sac@sbx", "sac-obs@sbx", "td3-obs@sbx", "sac-obs-economy@sbx", "sac@pre-17")
#: What SBX's PPO cannot take over from ppo.yml (printed with the ppo@sbx row).
SBX_PPO_UNMAPPED = ("SBX's actor clips its Gaussian mean to +-2 (clip_mean, SB3 has none); "
                    "its ortho_init is orthogonal init of its own layers, not SB3's "
                    "per-layer gains; JAX's threads are XLA's, torch's are pinned to 1")

# The entries of agents/learning/hyperparams/{ppo,sac}.yml before issue 17 (the baselines).
SHAPING_WRAPPER = [{"agents.learning.rewards.LyapunovReward": {"lyapunov_weight": 4.0, "effort_weight": 0.3}}]
LEGACY = {
    "ppo": {"n_envs": 16, "policy": "MlpPolicy", "normalize": "dict(norm_obs=True, norm_reward=True)",
            "n_steps": 128, "batch_size": 256, "n_epochs": 10, "gamma": 0.95, "gae_lambda": 0.9,
            "learning_rate": 3e-4, "clip_range": 0.2, "ent_coef": 0.0, "max_grad_norm": 0.5,
            "policy_kwargs": "dict(net_arch=[64, 64], log_std_init=-1.0)",
            "vec_env_wrapper": SHAPING_WRAPPER, "env_kwargs": {}, "backend": "sb3"},
    "sac": {"n_envs": 4, "policy": "MlpPolicy", "normalize": "dict(norm_obs=True, norm_reward=False)",
            "learning_rate": 1e-3, "buffer_size": 100000, "batch_size": 256, "learning_starts": 2000,
            "gamma": 0.95, "tau": 0.02, "train_freq": 1, "gradient_steps": 1, "ent_coef": "auto",
            "policy_kwargs": "dict(net_arch=[64, 64])", "vec_env_wrapper": SHAPING_WRAPPER,
            "env_kwargs": {}, "backend": "sb3"},
}
#: The pre-17 entries' reward wrapper reads the twin trajectory, as reward="lyapunov" does.
LEGACY_READS = describe_record(learned_record("ppo", {"reward": "lyapunov"}))


def load() -> str:
    """``uptime``'s three load averages."""
    return os.popen("uptime").read().strip().split("load average:")[-1].strip()


def parse_agents(text: str | None) -> list[str]:
    """The rows of ``--agents`` (comma-separated, "all" for every row), in run order.

    The reference row ``ppo`` is always measured (the ratio column divides by it); the
    raw env only when named or with "all".

    Raises:
        ValueError: One sentence naming an unknown row.
    """
    if text is None or text.strip() == "all":
        return list(ROWS)
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise ValueError(f"`--agents` must name at least one of {', '.join(ROWS)} (or all), "
                         f"got {text!r}.")
    for name in names:
        if name not in ROWS:
            raise ValueError(f"`--agents` must be a comma-separated list of {', '.join(ROWS)} "
                             f"(or all), got {name!r}.")
    chosen = {REFERENCE, *names}
    return [r for r in ROWS if r in chosen]


def agent_of(row: str) -> str:
    """The learned agent a row trains (``ppo@sbx`` → ``ppo``)."""
    return row.partition("@")[0]


def missing_extra(row: str) -> str | None:
    """Why ``row`` cannot run here (an optional library absent), or None."""
    import importlib.util

    agent = agent_of(row)
    if row.endswith("@sbx") and importlib.util.find_spec("sbx") is None:
        return "SBX not installed (extra gear-env[sbx], pip install sbx-rl)"
    if agent == "ppo_lstm" and importlib.util.find_spec("sb3_contrib") is None:
        return "sb3-contrib not installed (extra gear-env[recurrent])"
    if agent in LEARNED and LEARNED[agent].method in ("bc", "dagger") \
            and importlib.util.find_spec("imitation") is None:
        return "the imitation library is not installed (agents.teaching.imitation.INSTALL)"
    return None


def entry_of(row: str, env_id: str) -> dict[str, Any]:
    """The hyperparameters a row trains with: the shipped merged entry, or a pre-17 one."""
    from agents.learning.zoo import load_hyperparams

    if row in PRE17:
        load_hyperparams(agent_of(row), env_id)  # the env must have the entry train() reads
        return dict(LEGACY[agent_of(row)])
    return load_hyperparams(agent_of(row), env_id)


def warmup_steps(agent: str, hp: dict[str, Any], steps: int) -> int:
    """Env-steps of the untimed warm-up: long enough for every first call to compile.

    RL rows run it in the same ``learn`` call, before the timed window; BC and DAgger as
    a separate run.

    On-policy: two rollouts and their updates; off-policy: ``learning_starts`` and eight
    vector steps of updates; BC: 2048 teacher steps; DAgger: one round.
    """
    n = int(hp.get("n_envs", 1))
    method = LEARNED[agent].method if agent in LEARNED else "rl"
    if method == "bc":
        return min(steps, 2048)
    if method == "dagger":
        return int((hp.get("imitation") or {}).get("round_steps", 2048))
    if "n_steps" in hp:
        return max(2 * n * int(hp["n_steps"]), MIN_STEPS)
    return int(hp.get("learning_starts", 100)) + 8 * n


def sbx_ppo_policy_kwargs(text: str) -> dict[str, Any]:
    """ppo.yml's ``policy_kwargs`` for SBX's PPO: torch activations → their JAX functions.

    Raises:
        ValueError: For a key or an activation SBX's ``PPOPolicy`` has no counterpart of.
    """
    import jax  # optional (the `sbx` extra): JAX loads only for the ppo@sbx row
    from torch import nn

    from agents.learning.zoo import _eval_python

    given = dict(_eval_python("policy_kwargs", text) or {})
    activations = {nn.ReLU: jax.nn.relu, nn.Tanh: jax.numpy.tanh, nn.ELU: jax.nn.elu}
    out: dict[str, Any] = {"ortho_init": bool(given.pop("ortho_init", True))}  # SB3's default
    if "activation_fn" in given:
        fn = given.pop("activation_fn")
        if fn not in activations:
            raise ValueError(f"`policy_kwargs` activation_fn {fn!r} has no JAX counterpart here.")
        out["activation_fn"] = activations[fn]
    for key in ("net_arch", "log_std_init"):
        if key in given:
            out[key] = given.pop(key)
    if given:
        raise ValueError(f"`policy_kwargs` keys {', '.join(given)} of ppo.yml do not map to SBX's PPO.")
    return out


def algo_backend(row: str, hp: dict[str, Any]) -> str:
    """The table's "algo/backend" cell, e.g. ``PPO/SB3``, ``SAC/SBX``, ``BC→PPO policy/imitation``."""
    from agents.learning.training import algo_class

    agent = agent_of(row)
    backend = "sbx" if row.endswith("@sbx") else "sb3"
    method = LEARNED[agent].method
    if method in ("bc", "dagger"):
        return f"{method.upper() if method == 'bc' else 'DAgger'}→PPO policy/imitation"
    name = algo_class(agent, backend).__name__
    if method == "rlpd":
        name += "+demos"
    return f"{name}/{backend.upper()}"


def row_note(row: str, hp: dict[str, Any]) -> str:
    """What a row's figure covers beyond the table's columns."""
    agent = agent_of(row)
    parts = [f"{hp.get('n_envs', 1)} envs"]
    policy = str(hp.get("policy", "MlpPolicy"))
    if "." in policy:
        parts.append(f"policy {policy.rpartition('.')[2]}")
    wrapper = hp.get("vec_env_wrapper")
    if wrapper:
        items = wrapper if isinstance(wrapper, list) else [wrapper]
        names = [(next(iter(w)) if isinstance(w, dict) else str(w)).rpartition(".")[2] for w in items]
        parts.append(f"wrapper {', '.join(names)}")
    method = LEARNED[agent].method if agent in LEARNED else "rl"
    if method in ("bc", "dagger"):
        parts.append("env-steps = labelled samples; wall = rollouts + BC fits")
    elif method == "rlpd":
        parts.append("demonstrations collected before learn (not timed)")
    if agent == "ppo-orbit":
        parts.append("orbit search before learn (not timed)")
    if agent == "ogy-delay+ppo":
        parts.append("ogy-delay's design made before the window")
    if row == "ppo@sbx":
        parts.append("activation nn.ReLU → jax.nn.relu; " + SBX_PPO_UNMAPPED)
    if "learning_starts" in hp:
        parts.append(f"window after learning_starts {hp['learning_starts']}")
    return "; ".join(parts)


def raw_env_rate(env_id: str, n: int, steps: int, **extra) -> dict[str, Any]:
    """Env-steps/s of the native vector env under random actions (resets included)."""
    import gymnasium as gym

    from gear_env._compat import AutoresetMode
    from gear_env.envs.vector import HelicalGearVectorEnv

    spec = gym.spec(env_id)
    venv = HelicalGearVectorEnv(n, **{**spec.kwargs, **extra}, max_episode_steps=spec.max_episode_steps,
                                autoreset_mode=AutoresetMode.SAME_STEP)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (steps, n, venv.single_action_space.shape[0])).astype(np.float32)
    venv.reset(seed=0)
    venv.step(acts[0])  # compiled
    t = time.perf_counter()
    for a in acts:
        venv.step(a)
    seconds = time.perf_counter() - t
    venv.close()
    return {"n_envs": n, "steps": n * steps, "seconds": round(seconds, 2), "rate": n * steps / seconds}


def window_timer(mark: int):
    """An SB3 callback that times ``model.learn`` from the first rollout at ``mark`` env-steps on.

    The mark is taken at the start of a rollout (``_on_rollout_start``: after the
    previous update, for PPO and for SAC alike), the end at the end of training, so the
    window holds whole rollouts and updates and none of the compilation before the mark.
    """
    from stable_baselines3.common.callbacks import BaseCallback  # optional (the `train` extra)

    class WindowTimer(BaseCallback):
        def __init__(self):
            super().__init__()
            self.start: tuple[float, int] | None = None
            self.end: tuple[float, int] | None = None

        def _on_rollout_start(self) -> None:
            if self.start is None and self.num_timesteps >= mark:
                self.start = (time.perf_counter(), self.num_timesteps)

        def _on_step(self) -> bool:
            return True

        def _on_training_end(self) -> None:
            self.end = (time.perf_counter(), self.num_timesteps)

    return WindowTimer()


def train_rate(row: str, env_id: str, hp: dict[str, Any], steps: int, tmp: Path) -> dict[str, Any]:
    """Train the row's entry for a warm-up and then ``steps`` env-steps; the timed figures.

    RL rows train once for warm-up + ``steps`` and time the window after the warm-up
    (:func:`window_timer`): a model's first calls compile (JAX's jit compiles again for
    every new SBX model, so a separate warm-up run would not keep it out). BC and DAgger
    have no rollout callbacks: they train an untimed warm-up run first, then the timed
    one (``TrainResult.train_seconds``: torch compiles nothing).
    """
    from agents.teaching import train_agent

    agent = agent_of(row)
    hp = dict(hp)
    n_envs = int(hp.pop("n_envs"))
    hp.pop("n_timesteps", None)
    hp["backend"] = "sbx" if row.endswith("@sbx") else "sb3"
    common: dict[str, Any] = dict(env_id=env_id, n_envs=n_envs, hyperparams=hp, progress_bar=False,
                                  tensorboard=False)
    if row == "ppo@sbx":
        common["model_kwargs"] = {"policy_kwargs": sbx_ppo_policy_kwargs(hp["policy_kwargs"])}
    warm = warmup_steps(agent, {**hp, "n_envs": n_envs}, steps)
    if LEARNED[agent].method in ("bc", "dagger"):
        train_agent(agent, out=tmp / "warm", timesteps=warm, **common)
        res = train_agent(agent, out=tmp / "run", timesteps=steps, **common)
        return {"n_envs": n_envs, "steps": res.num_timesteps, "seconds": round(res.train_seconds, 2),
                "rate": res.num_timesteps / res.train_seconds, "warmup_steps": warm,
                "window": "whole run after a separate warm-up run"}
    timer = window_timer(warm)
    res = train_agent(agent, out=tmp / "run", timesteps=warm + steps, extra_callbacks=[timer], **common)
    if timer.start is None or timer.end is None:
        raise RuntimeError(f"{row}: the run ended before its warm-up of {warm} env-steps")
    n = timer.end[1] - timer.start[1]
    seconds = timer.end[0] - timer.start[0]
    return {"n_envs": n_envs, "steps": n, "seconds": round(seconds, 2), "rate": n / seconds,
            "warmup_steps": timer.start[1], "learn_seconds_total": round(res.train_seconds, 2),
            "window": f"env-steps {timer.start[1]}-{timer.end[1]} of one learn call"}


def write_json(path: str | None, payload: dict[str, Any]) -> None:
    """Write the figures so far (atomically: a killed run leaves a whole file)."""
    if path is None:
        return
    from gear_env.parallel import atomic_write_bytes

    atomic_write_bytes(path, (json.dumps(payload, indent=1) + "\n").encode())


def print_table(rows: dict[str, dict[str, Any]], ref: float) -> None:
    """The table: agent | algo/backend | reads in training | env-steps | wall s | env-steps/s | ratio."""
    head = (f"{'agent':<26} {'algo/backend':<24} {'reads in training':<46} {'env-steps':>9} "
            f"{'wall s':>7} {'env-steps/s':>11} {'x SB3 PPO':>9}")
    print(head)
    print("-" * len(head))
    for r in rows.values():
        print(f"{r['label']:<26} {r['algo_backend']:<24} {r['reads']:<46} {r['steps']:>9} "
              f"{r['seconds']:>7.1f} {r['rate']:>11,.0f} {r['rate'] / ref:>9.2f}")


def main(argv: list[str] | None = None) -> int:
    """Parse the command line, measure every chosen row, print the table; 2 on bad input."""
    ap = argparse.ArgumentParser(
        prog="bench_training.py", description=__doc__.split("\n")[0],
        epilog=f"rows: {', '.join(ROWS)}. ppo (SB3, shipped entry) is always measured, first "
               "and again last: the ratio column divides by the first.")
    ap.add_argument("--env", default=DEFAULT_ENV, help=f"suite train split (default {DEFAULT_ENV})")
    ap.add_argument("--agents", default=None,
                    help="comma-separated rows to measure (default all; see below)")
    ap.add_argument("--steps", type=int, default=DEFAULT_STEPS,
                    help=f"env-steps of every timed run (default {DEFAULT_STEPS}; >= {MIN_STEPS})")
    ap.add_argument("--raw-steps", type=int, default=256, help="vector steps of the raw env rows")
    ap.add_argument("--json", default=None, help="also write the figures here (atomically)")
    args = ap.parse_args(argv)
    try:
        from agents.envs import check_env_id
        from gear_env import _validate as v

        chosen = parse_agents(args.agents)
        named = set() if args.agents is None else {t.strip() for t in args.agents.split(",")}
        steps = v.integer_at_least("--steps", args.steps, MIN_STEPS)
        v.integer_at_least("--raw-steps", args.raw_steps, 1)
        check_env_id(args.env)
        if args.json is not None and Path(args.json).is_dir():
            raise ValueError(f"`--json` must be a file path, got the directory {args.json!r}.")
        entries: dict[str, dict[str, Any]] = {}
        skipped: dict[str, str] = {}
        for row in chosen:
            if row == RAW:
                continue
            try:
                entries[row] = entry_of(row, args.env)
            except ValueError:
                if row in named or row == REFERENCE:
                    raise ValueError(f"`--env` must be a train split with an entry for {row!r} "
                                     f"(agents/learning/hyperparams/{agent_of(row)}.yml), got "
                                     f"{args.env!r}.") from None
                skipped[row] = f"no entry for {args.env}"
    except ValueError as exc:
        print(f"bench_training.py: error: {exc}", file=sys.stderr)
        return 2

    for row in chosen:
        why = missing_extra(row) if row != RAW else None
        if why is not None:
            skipped[row] = why
    before = load()
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    print(f"{stamp}, {args.env}, {steps} env-steps per timed run; load before: {before} "
          f"(compile and warm-up excluded everywhere)")
    for row, why in skipped.items():
        print(f"skipped {row}: {why}")
    payload: dict[str, Any] = {"env": args.env, "steps": steps, "date": stamp, "load_before": before,
                               "rows": {}, "skipped": skipped}
    rows: dict[str, dict[str, Any]] = payload["rows"]
    ppo_n = int(entries[REFERENCE]["n_envs"])
    order = [r for r in chosen if r not in skipped] + [f"{REFERENCE} (repeat)"]
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for i, row in enumerate(order):
            row_load = load()
            print(f"[{i + 1}/{len(order)}] {row} (load {row_load}) ...", flush=True)
            if row == RAW:
                ppo_env = entries[REFERENCE].get("env_kwargs") or {}
                for label, extra in (("raw env (ppo.yml reward)", ppo_env), ("raw env (env's reward)", {})):
                    r = raw_env_rate(args.env, ppo_n, args.raw_steps, **extra)
                    rows[label] = {**r, "label": label, "algo_backend": "native vector env",
                                   "reads": "—", "load": row_load, "note": "random actions"}
                write_json(args.json, payload)
                continue
            key = REFERENCE if row.endswith("(repeat)") else row
            hp = entries[key]
            r = train_rate(key, args.env, hp, steps, tmp / f"r{i}")
            if key in PRE17:
                reads = LEGACY_READS
            else:
                reads = describe_record(learned_record(agent_of(key), hp.get("env_kwargs") or {}))
            rows[row] = {**r, "label": row, "algo_backend": algo_backend(key, hp), "reads": reads,
                         "load": row_load, "note": row_note(key, hp)}
            print(f"    {r['steps']} env-steps in {r['seconds']} s: {r['rate']:,.0f} env-steps/s", flush=True)
            write_json(args.json, payload)
    after = load()
    payload["load_after"] = after
    ref = rows[REFERENCE]["rate"]
    for r in rows.values():
        r["ratio_to_sb3_ppo"] = r["rate"] / ref
    print()
    print_table(rows, ref)
    print("notes:")
    for r in rows.values():
        print(f"  {r['label']}: {r['note']}")
    if "ppo@pre-17" in rows:
        base, new = rows["ppo@pre-17"]["rate"], rows[REFERENCE]["rate"]
        met = new >= 50_000 and new >= 10 * base
        print(f"issue 17's target PPO >= 50,000 env-steps/s and >= 10x pre-17: {new:,.0f} env-steps/s, "
              f"{new / base:.1f}x -> {'met' if met else 'MISSED'}")
    if "sac@pre-17" in rows:
        base = rows["sac@pre-17"]["rate"]
        best = max(rows[k]["rate"] for k in ("sac", "sac@sbx") if k in rows)
        print(f"issue 17's target SAC >= 5x pre-17: {best / base:.1f}x -> "
              f"{'met' if best >= 5 * base else 'MISSED'}")
    print(f"load after: {after}")
    write_json(args.json, payload)
    return 0


if __name__ == "__main__":
    sys.exit(main())
