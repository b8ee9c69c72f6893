"""rl-zoo3 reads every shipped hyperparameter yml that is a plain SB3 entry (issue 25):
``rl_zoo3.train`` itself trains each algorithm's entry, and each learned agent's of
``AGENT_YMLS``, for a few hundred steps and saves a model (which ymls are not, and why:
``AGENT_YMLS``' comment).

Our trainer's own keys (``backend``, ``eval_freq``, ``save_freq``) are not in these files but
in ``<algo>.train.yml`` beside them (``agents.learning.zoo``): rl-zoo3 hands every key it
does not know to the algorithm's constructor, which rejected them before.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

# Looked up, never imported here: importing rl_zoo3 replaces Gymnasium's TimeLimit for the
# whole process (rl_zoo3.gym_patches), which would change every later test's infos. It runs
# in its own subprocess below.
pytestmark = pytest.mark.skipif(importlib.util.find_spec("rl_zoo3") is None,
                                reason="rl-zoo3 comes with the `dev` extra")

ROOT = Path(__file__).resolve().parents[1]
HYPERPARAMS = ROOT / "agents" / "learning" / "hyperparams"
ENV_ID = "gear_env/HelicalGear-v0"
# Few envs, short rollouts and a small replay: the entry's own values for everything else.
TINY = {
    "ppo": ["n_envs:2", "n_steps:64", "batch_size:64"],
    "ppo_lstm": ["n_envs:2", "n_steps:32", "batch_size:64"],
    "a2c": ["n_envs:2"],
    "sac": ["n_envs:2", "learning_starts:64", "batch_size:32", "buffer_size:1000", "gradient_steps:1"],
    "td3": ["n_envs:2", "learning_starts:64", "batch_size:32", "buffer_size:1000"],
}
# The learned agents' own ymls that are plain SB3 entries, by the algorithm rl-zoo3 runs them
# with (`--algo`); each is read with `-conf <name>.yml`. The others are not rl-zoo3 runs:
# ppo-asym, ppo-orbit and ogy-delay+ppo wrap our native vector env (their
# `vec_env_wrapper` refuses SB3's DummyVecEnv, which rl-zoo3 builds), and bc-ogy,
# dagger-ogy, dagger-lqr and rlpd-ogy are imitation or demonstration methods that only
# `train.py` runs (agents.teaching).
AGENT_YMLS = {"ppo-obs": "ppo", "sac-obs": "sac", "td3-obs": "td3", "sac-obs-economy": "sac",
              "ppo-band": "ppo",
              "ppo-band-lyap": "ppo"}
# All algorithms in one process (one import of torch, SB3 and numba), each through
# rl_zoo3.train's own command line; a failure ends the process with its exit code.
RUNNER = """
import json, sys
from rl_zoo3.train import train
for argv in json.loads(sys.argv[1]):
    sys.argv = ["rl_zoo3.train", *argv]
    train()
"""


def _argv(algo: str, log: Path, conf: str | None = None) -> list[str]:
    return ["--algo", algo, "--env", ENV_ID, "--gym-packages", "gear_env",
            "-conf", str(HYPERPARAMS / f"{conf or algo}.yml"), "-n", "256", "--seed", "0",
            "--eval-freq", "-1", "--log-folder", str(log), "--hyperparams", *TINY[algo]]


def test_rl_zoo3_trains_every_shipped_entry(tmp_path):
    algos = [a for a in TINY if a != "ppo_lstm" or _has("sb3_contrib")]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]),
        "NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    # (yml name, rl-zoo3 algorithm, log folder): each agent yml logs into a folder of its own.
    runs = [(a, a, tmp_path) for a in algos]
    runs += [(name, algo, tmp_path / name) for name, algo in AGENT_YMLS.items()]
    run = subprocess.run([sys.executable, "-c", RUNNER,
                          json.dumps([_argv(algo, log, conf) for conf, algo, log in runs])],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    for conf, algo, log in runs:
        run_dir = log / algo / f"{ENV_ID.replace('/', '-')}_1"
        assert (run_dir / f"{ENV_ID.replace('/', '-')}.zip").stat().st_size > 0, algo
        # rl-zoo3 trained with our entry: its saved hyperparameters are the yml's, with
        # the overrides above.
        saved = yaml.load((run_dir / ENV_ID.replace("/", "-") / "config.yml").read_text(),
                          Loader=yaml.UnsafeLoader)
        used = dict(saved)
        entry = yaml.safe_load((HYPERPARAMS / f"{conf}.yml").read_text())[ENV_ID]
        assert used["gamma"] == entry["gamma"] and used["policy_kwargs"] == entry["policy_kwargs"], conf
        assert used.get("env_kwargs") == entry.get("env_kwargs"), conf
        assert used["n_envs"] == 2, conf
        assert not {"backend", "eval_freq", "save_freq", "authority"} & set(used), conf


def _has(module: str) -> bool:
    return importlib.util.find_spec(module) is not None
