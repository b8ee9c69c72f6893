"""End-to-end training throughput of PPO and SAC on a suite task, against the raw env.

    python benchmarks/bench_training.py [--env gear_env/Fixed-train-v0] [--json out.json]

One run measures, interleaved on the same machine state:

- the raw native vector env (``HelicalGearVectorEnv.step`` with random actions, resets
  included) at the shipped PPO entry's ``n_envs``, with the training reward
  (``reward="lyapunov"``, whose twin doubles the kernel work) and without it;
- PPO with the entry of ``agents/learning/hyperparams/ppo.yml`` before issue 17 (16 envs,
  128-step rollouts, 10 epochs of 256, the Python ``LyapunovReward`` wrapper): the
  baseline; and PPO with the shipped entry;
- SAC with the entry before issue 17 on SB3 (4 envs, one gradient step per vector
  step, the wrapper): the baseline; the shipped entry on SB3; and the shipped entry on
  SBX (JAX) when the extra ``gear-env[sbx]`` is installed.

Every training figure is ``model.learn``'s wall time (``TrainResult.train_seconds``:
rollouts, updates, the yml's EvalCallback and CheckpointCallback, no TensorBoard, no
progress bar) for the env-steps it took. **Compilation is excluded**: each
configuration first trains a short warm-up run in the same process (numba's cached
kernels load, torch and JAX compile their first calls), which is not counted.
``uptime``'s load is printed before and after: on a shared machine the absolute
figures move with it, the ratios of one run much less.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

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


def load() -> str:
    return os.popen("uptime").read().strip().split("load average:")[-1].strip()


def raw_env_rate(env_id: str, n: int, steps: int, **extra) -> float:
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
    return n * steps / (time.perf_counter() - t)


def train_rate(algo: str, env_id: str, hyperparams: dict, steps: int, warmup: int, tmp: Path) -> dict:
    from agents.learning.training import train

    hp = dict(hyperparams)
    n_envs = int(hp.pop("n_envs"))
    hp.pop("n_timesteps", None)
    common = dict(env_id=env_id, n_envs=n_envs, hyperparams=hp, progress_bar=False, tensorboard=False)
    train(algo, out=tmp / "warm", timesteps=warmup, **common, eval_freq=10**9, save_freq=10**9)
    res = train(algo, out=tmp / "run", timesteps=steps, **common)
    return {"n_envs": n_envs, "steps": res.num_timesteps, "seconds": round(res.train_seconds, 2),
            "rate": res.num_timesteps / res.train_seconds}


def main() -> None:
    from agents.learning.training import sbx_available
    from agents.learning.zoo import load_hyperparams

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--env", default="gear_env/Fixed-train-v0", help="suite task (train split)")
    ap.add_argument("--ppo-steps", type=int, default=262_144)
    ap.add_argument("--baseline-ppo-steps", type=int, default=16_384)
    ap.add_argument("--sac-steps", type=int, default=16_384)
    ap.add_argument("--baseline-sac-steps", type=int, default=4_000)
    ap.add_argument("--env-steps", type=int, default=256, help="vector steps of the raw env")
    ap.add_argument("--json", default=None, help="also write the figures here")
    args = ap.parse_args()

    ppo = load_hyperparams("ppo", args.env)
    sac = load_hyperparams("sac", args.env)
    n = int(ppo["n_envs"])
    rows: dict[str, dict] = {}
    before = load()
    print(f"load before: {before}   (2-core machine; compile time excluded everywhere)")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        rows["raw env (lyapunov reward)"] = {"n_envs": n, "rate": raw_env_rate(
            args.env, n, args.env_steps, **ppo["env_kwargs"])}
        rows["raw env (dispersion reward)"] = {"n_envs": n, "rate": raw_env_rate(args.env, n, args.env_steps)}
        rows["PPO baseline (pre-17 yml)"] = train_rate("ppo", args.env, LEGACY["ppo"],
                                                       args.baseline_ppo_steps, 2048, tmp / "p0")
        rows["PPO shipped yml"] = train_rate("ppo", args.env, ppo, args.ppo_steps, 16 * n, tmp / "p1")
        rows["SAC baseline (pre-17 yml, SB3)"] = train_rate("sac", args.env, LEGACY["sac"],
                                                            args.baseline_sac_steps, 2200, tmp / "s0")
        rows["SAC shipped yml on SB3"] = train_rate("sac", args.env, {**sac, "backend": "sb3"},
                                                    args.sac_steps, 4096, tmp / "s1")
        if sbx_available():
            rows["SAC shipped yml on SBX"] = train_rate("sac", args.env, {**sac, "backend": "sbx"},
                                                        args.sac_steps, 4096, tmp / "s2")
        else:
            print("SBX not installed (extra gear-env[sbx]): SAC on SBX not measured")
    after = load()
    raw = rows["raw env (lyapunov reward)"]["rate"]
    base = {"PPO": rows["PPO baseline (pre-17 yml)"]["rate"],
            "SAC": rows["SAC baseline (pre-17 yml, SB3)"]["rate"]}
    print(f"{'configuration':<32} {'envs':>5} {'env-steps':>10} {'wall s':>8} {'env-steps/s':>12} "
          f"{'x baseline':>10} {'/ raw env':>9}")
    for name, r in rows.items():
        algo = name[:3]
        xb = f"{r['rate'] / base[algo]:.1f}" if algo in base else ""
        print(f"{name:<32} {r['n_envs']:>5} {r.get('steps', ''):>10} {r.get('seconds', ''):>8} "
              f"{r['rate']:>12,.0f} {xb:>10} {r['rate'] / raw:>9.3f}")
    p_new = rows["PPO shipped yml"]["rate"]
    s_best = max(r["rate"] for k, r in rows.items() if k.startswith("SAC shipped"))
    ppo_met = p_new >= 50_000 and p_new >= 10 * base["PPO"]
    print(f"target PPO >= 50,000 env-steps/s and >= 10x baseline: {p_new:,.0f} env-steps/s, "
          f"{p_new / base['PPO']:.1f}x -> {'met' if ppo_met else 'MISSED'}")
    print(f"target SAC >= 5x baseline: {s_best / base['SAC']:.1f}x -> "
          f"{'met' if s_best >= 5 * base['SAC'] else 'MISSED'}")
    print(f"load after: {after}")
    if args.json:
        Path(args.json).write_text(json.dumps({"env": args.env, "load_before": before, "load_after": after,
                                               "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
