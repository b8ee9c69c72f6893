"""SB3 training for ``gear_env/HelicalGear-v0``: hyperparameters, env, callbacks, resume.

``train(...)`` is the whole of ``train.py``. It reads the algorithm's entry from
``agents/learning/hyperparams/<algo>.yml`` (rl-baselines3-zoo format, keyed by env id, so
that ``python -m rl_zoo3.train --algo ppo --env gear_env/HelicalGear-v0 --gym-packages
gear_env -conf agents/learning/hyperparams/ppo.yml`` reads the same numbers;
tests/test_rl_zoo.py runs it), merged with our trainer's own keys from
``<algo>.train.yml`` (:mod:`agents.learning.zoo`), trains on the native vector env through
its SB3 adapter, and writes::

    DIR/model.zip            the final model
    DIR/vecnormalize.pkl     the VecNormalize statistics, when the entry sets ``normalize``
    DIR/config.yml           the merged hyperparameters, env kwargs, the env's named model
                             (env_model), seed and versions
    DIR/best/                EvalCallback's best model (and its vecnormalize.pkl)
    DIR/checkpoints/         CheckpointCallback's models (+ vecnormalize / replay buffer)
    DIR/eval/evaluations.npz EvalCallback's learning curve
    DIR/tb/                  TensorBoard logs

``train(..., resume=True)`` continues from the newest checkpoint in ``DIR/checkpoints``
up to the same total budget.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import importlib.util
import os
import re
import sys
import time
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml

from agents.envs import (
    ALGO_EXTRAS,
    ALGOS,
    DEFAULT_ALGO,
    DEFAULT_ENV_ID,
    RL_METHODS,
    TRAIN_EVAL_SEED_OFFSET,
    check_env_id,
    check_env_kwargs,
    make_env,
    parse_env_kwargs,
)
from agents.learning.learned import LEARNED, learned_record
from agents.learning.rewards import INFO_KEYS
from agents.learning.zoo import load_hyperparams, split_hyperparams
from gear_env import _validate as v

#: Implementations of the algorithms: SB3 (PyTorch, the default) and SBX (JAX, the
#: optional extra ``gear-env[sbx]``; SAC, TD3 and PPO only).
BACKENDS = ("sb3", "sbx")
#: The extra that installs SBX.
SBX_EXTRA = "gear-env[sbx]"


def sbx_available() -> bool:
    """Whether SBX (``sbx-rl``, the extra ``gear-env[sbx]``) imports."""
    return importlib.util.find_spec("sbx") is not None


#: The extra that installs sb3-contrib (RecurrentPPO, the algorithm ``ppo_lstm``).
RECURRENT_EXTRA = ALGO_EXTRAS["ppo_lstm"]


def sb3_contrib_available() -> bool:
    """Whether sb3-contrib (the extra ``gear-env[recurrent]``) imports."""
    return importlib.util.find_spec("sb3_contrib") is not None


def check_algo_available(algo: str) -> str:
    """Return ``algo`` if it is one of ``ALGOS`` and its optional extra is installed.

    Cheap (nothing is imported), so that a benchmark with ``ppo_lstm`` fails before its
    first job rather than in each of them.

    Raises:
        ValueError: For an unknown algorithm, or ``ppo_lstm`` without sb3-contrib.
    """
    v.choice("algo", algo, ALGOS)
    if ALGO_EXTRAS.get(algo) == "gear-env[imitation]" and importlib.util.find_spec("imitation") is None:
        raise ValueError(f"`algo` {algo!r} needs the optional library imitation, which is not "
                         f"installed: pip install 'gear-env[imitation]' && pip install --no-deps imitation.")
    if algo == "ppo_lstm" and not sb3_contrib_available():
        raise ValueError(f"`algo` 'ppo_lstm' (RecurrentPPO) needs the optional extra "
                         f"{RECURRENT_EXTRA} (pip install sb3-contrib), which is not installed.")
    return algo


@dataclasses.dataclass(frozen=True)
class TrainResult:
    """Where one training run put its files, and how long it took.

    Attributes:
        out: The run directory.
        model_path: ``out/model.zip``.
        vecnormalize_path: ``out/vecnormalize.pkl``, or None without normalisation.
        config_path: ``out/config.yml``.
        best_dir: ``out/best``.
        eval_log: ``out/eval/evaluations.npz`` (EvalCallback's curve), or None.
        tensorboard_dir: ``out/tb``.
        num_timesteps: Environment steps the model has seen in total.
        train_seconds: Wall time of ``model.learn`` in this call.
        resumed_from: The checkpoint this run continued from, or None.
    """

    out: Path
    model_path: Path
    vecnormalize_path: Path | None
    config_path: Path
    best_dir: Path
    eval_log: Path | None
    tensorboard_dir: Path
    num_timesteps: int
    train_seconds: float
    resumed_from: Path | None


def algo_class(algo: str, backend: str = "sb3"):
    """The class of ``algo`` (one of ``ALGOS``) in ``backend`` ("sb3" or "sbx").

    ``ppo_lstm`` is sb3-contrib's ``RecurrentPPO`` (PyTorch, the SB3 backend only).

    Raises:
        ValueError: For an unknown algorithm or backend, for SBX or ``ppo_lstm`` without
            their extra installed, and for A2C or ``ppo_lstm`` on SBX (it has neither).
    """
    algo = LEARNED[v.choice("algo", algo, ALGOS)].algo  # a method's policy: its base algorithm
    v.choice("backend", backend, BACKENDS)
    algo = RL_METHODS.get(algo, algo)  # a named method trains with its SB3 algorithm
    if backend == "sbx":
        if not sbx_available():
            raise ValueError(f"`backend` 'sbx' needs the optional extra {SBX_EXTRA} "
                             f"(pip install sbx-rl), which is not installed.")
        import sbx  # optional (the `jax` extra): SBX loads only for backend: sbx

        classes = {"ppo": sbx.PPO, "sac": sbx.SAC, "td3": sbx.TD3}
        if algo not in classes:
            raise ValueError(f"`backend` 'sbx' has ppo, sac and td3, got algo {algo!r}.")
        return classes[algo]
    if algo == "ppo_lstm":
        check_algo_available(algo)
        # optional (the `recurrent` extra): sb3-contrib loads only for ppo_lstm
        from sb3_contrib import RecurrentPPO

        return RecurrentPPO
    import stable_baselines3 as sb3  # optional (the `train` extra): SB3 loads only when training

    return {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3, "a2c": sb3.A2C}[algo]


def resolve_backend(requested: Any) -> str:
    """The backend a run uses: the entry's ``backend`` ("sb3" default, or "sbx").

    ``"sbx"`` falls back to ``"sb3"`` with a warning when the extra is not installed,
    so that the shipped yml trains everywhere; ``config.yml`` records the one used.
    """
    backend = v.choice("backend", str(requested or "sb3"), BACKENDS)
    if backend == "sbx" and not sbx_available():
        warnings.warn(f"backend 'sbx' needs the optional extra {SBX_EXTRA}; training with "
                      f"SB3 (PyTorch) instead.", stacklevel=2)
        return "sb3"
    return backend


def _policy(name: str):
    """An SB3 policy alias ("MlpPolicy") as it is, or a ``module.Class`` path imported."""
    module, _, cls = str(name).rpartition(".")
    if not module:
        return name
    try:
        return getattr(importlib.import_module(module), cls)
    except (ImportError, AttributeError):
        raise ValueError(f"`policy` must be an SB3 alias or an importable class, got {name!r}.") from None


def make_vec_env(env_id: str, env_kwargs: Mapping[str, Any], n_envs: int, seed: int,
                 *, info_keys: tuple[str, ...] | None = None):
    """The native vector env of ``env_id`` behind its SB3 ``VecEnv`` adapter, seeded.

    Every id registered on ``HelicalGearEnv`` (``HelicalGear-v0`` and the suite's splits)
    runs on the native vector env with the id's registered keywords and time limit under
    ``env_kwargs``: one parallel region steps all ``n_envs`` per step. Other ids get
    SB3's own (Python) vector env.

    Args:
        env_id: A registered id.
        env_kwargs: Constructor keywords, checked against the env's signature.
        n_envs: Number of sub-environments.
        seed: Sub-environment i gets seed ``seed + i`` (Gymnasium's vector seeding).
        info_keys: Env info keys copied into SB3's per-env info dicts; None (default)
            those ``agents.learning.rewards.LyapunovReward`` reads, ``()`` none (fastest: the
            env's own ``reward="lyapunov"`` needs none).

    Returns:
        A ``stable_baselines3.common.vec_env.VecEnv``.
    """
    from gear_env.envs.sb3 import make_sb3_vec_env  # optional (the `train` extra): this module imports SB3

    kwargs = check_env_kwargs(env_id, env_kwargs)
    spec = gym.spec(env_id)
    if spec.entry_point != _GEAR_ENTRY_POINT:  # any other env: SB3's own (Python) vector env
        # optional (the `train` extra): SB3 loads only when training
        from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env

        return sb3_make_vec_env(env_id, n_envs=n_envs, seed=seed, env_kwargs=kwargs)
    kwargs = {**dict(spec.kwargs or {}), **kwargs}
    kwargs.setdefault("max_episode_steps", spec.max_episode_steps)
    # Only the keys asked for: VecMonitor adds "episode" itself, and copying the env's
    # whole info dicts would cost more than the kernel call.
    keys = INFO_KEYS if info_keys is None else tuple(info_keys)
    return make_sb3_vec_env(n_envs, seed=seed, info_keys=keys, **kwargs)


_GEAR_ENTRY_POINT = "gear_env.envs.helical_gear:HelicalGearEnv"


def _latest_checkpoint(ckpt_dir: Path) -> tuple[Path, int] | None:
    best: tuple[Path, int] | None = None
    if not ckpt_dir.is_dir():
        return None
    for f in ckpt_dir.glob("model_*_steps.zip"):
        m = re.fullmatch(r"model_(\d+)_steps\.zip", f.name)
        if m and (best is None or int(m.group(1)) > best[1]):
            best = (f, int(m.group(1)))
    return best


def _save_vecnormalize_callback(path: Path):
    # optional (the `train` extra): SB3 loads only when training
    from stable_baselines3.common.callbacks import BaseCallback

    class SaveVecNormalize(BaseCallback):
        """Save the VecNormalize statistics next to EvalCallback's new best model."""

        def _on_step(self) -> bool:
            venv = self.model.get_vec_normalize_env()
            if venv is not None:
                path.mkdir(parents=True, exist_ok=True)
                venv.save(str(path / "vecnormalize.pkl"))
            return True

    return SaveVecNormalize()


def train(
    algo: str,
    *,
    env_id: str = DEFAULT_ENV_ID,
    env_kwargs: Mapping[str, Any] | None = None,
    out: str | os.PathLike,
    timesteps: int | None = None,
    n_envs: int | None = None,
    seed: int = 0,
    hyperparams: Mapping[str, Any] | None = None,
    hyperparams_path: str | os.PathLike | None = None,
    resume: bool = False,
    progress_bar: bool = True,
    tensorboard: bool = True,
    eval_freq: int | None = None,
    eval_episodes: int | None = None,
    save_freq: int | None = None,
    torch_threads: int = 1,
    verbose: int = 0,
    extra_callbacks: list | None = None,
    model_kwargs: Mapping[str, Any] | None = None,
) -> TrainResult:
    """Train one SB3 agent on the native vector env and save everything under ``out``.

    Args:
        algo: "ppo", "sac", "td3", "a2c" or "ppo_lstm" (RecurrentPPO, the extra
            ``gear-env[recurrent]``).
        env_id: Gymnasium id; its entry in the yml supplies the defaults.
        env_kwargs: Env keywords; they override the entry's ``env_kwargs``.
        out: Run directory (created).
        timesteps: Total budget; default the entry's ``n_timesteps``.
        n_envs: Sub-environments; default the entry's ``n_envs``.
        seed: Seeds the model (torch, numpy) and the envs (``seed + i``).
        hyperparams: Overrides of entry keys, e.g. ``{"policy_kwargs": "dict(net_arch=[8])"}``.
        hyperparams_path: Another yml in the zoo format.
        resume: Continue from the newest checkpoint in ``out/checkpoints``.
        progress_bar: SB3's progress bar.
        tensorboard: Write TensorBoard logs to ``out/tb``.
        eval_freq: EvalCallback period in total env steps (divided by ``n_envs`` internally).
        eval_episodes: Episodes per EvalCallback evaluation.
        save_freq: CheckpointCallback period in total env steps (divided by ``n_envs``).
        torch_threads: ``torch.set_num_threads``; 1 because the machine's cores are shared
            and the policy networks are small.
        verbose: SB3 verbosity.
        extra_callbacks: More SB3 callbacks, e.g. ``agents.benchmark.curves.curve_callback``.
        model_kwargs: More constructor keywords, not written to config.yml (e.g. RLPD's
            replay buffer of demonstrations, ``agents.teaching.rlpd``).

    Returns:
        A ``TrainResult``.
    """
    import torch  # optional (the `train` extra): torch loads only when a model is trained or loaded

    # optional (the `train` extra): SB3 loads only when training
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback, EvalCallback

    # optional (the `train` extra): SB3 loads only when training
    from stable_baselines3.common.vec_env import VecFrameStack, VecMonitor, VecNormalize

    check_env_id(env_id)
    seed = v.integer_at_least("seed", seed, 0)
    model_kwargs_extra = model_kwargs
    raw = load_hyperparams(algo, env_id, path=hyperparams_path)
    raw.update(dict(hyperparams or {}))
    if timesteps is not None:
        raw["n_timesteps"] = v.integer_at_least("timesteps", timesteps, 1)
    if n_envs is not None:
        raw["n_envs"] = v.integer_at_least("n_envs", n_envs, 1)
    for name, value in (("eval_freq", eval_freq), ("eval_episodes", eval_episodes),
                        ("save_freq", save_freq)):
        if value is not None:
            raw[name] = v.integer_at_least(name, value, 1)
    merged_env_kwargs = dict(raw.get("env_kwargs") or {})
    merged_env_kwargs.update(dict(env_kwargs or {}))
    raw["env_kwargs"] = merged_env_kwargs
    check_env_kwargs(env_id, merged_env_kwargs)

    backend = resolve_backend(raw.get("backend"))
    raw["backend"] = backend
    cls = algo_class(algo, backend)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(v.integer_at_least("torch_threads", torch_threads, 1))

    n_envs_ = v.integer_at_least("n_envs", raw.get("n_envs", 1), 1)
    # The env's info keys only for a Python reward wrapper that reads them: the env's own
    # reward="lyapunov" needs none, and SB3 then gets empty per-env info dicts.
    info_keys = None if raw.get("vec_env_wrapper") else ()
    env = make_vec_env(env_id, merged_env_kwargs, n_envs_, seed, info_keys=info_keys)
    model_record = _model_record(env)
    n_actions = int(np.prod(env.action_space.shape))
    model_kwargs, meta = split_hyperparams(raw, n_actions)
    model_kwargs.update(dict(model_kwargs_extra or {}))
    # One sub-env per evaluation episode: EvalCallback runs them side by side.
    eval_env = make_vec_env(env_id, merged_env_kwargs, meta["eval_episodes"],
                            TRAIN_EVAL_SEED_OFFSET + seed, info_keys=info_keys)
    for wrapper, wkwargs in meta["vec_env_wrapper"]:
        env, eval_env = wrapper(env, **wkwargs), wrapper(eval_env, **wkwargs)
    # VecMonitor outside the reward wrapper: episode returns (and EvalCallback's curve and
    # best model) are those of the training objective.
    env, eval_env = VecMonitor(env), VecMonitor(eval_env)
    if meta["frame_stack"] > 1:
        # Memory: the last k observations, stacked before VecNormalize, as
        # agents.evaluate.SB3Agent stacks the raw observations and then normalises them.
        env = VecFrameStack(env, meta["frame_stack"])
        eval_env = VecFrameStack(eval_env, meta["frame_stack"])
    if meta["normalize"] is not None:
        env = VecNormalize(env, **meta["normalize"])
        eval_env = VecNormalize(eval_env, training=False, norm_reward=False,
                                **{k: x for k, x in meta["normalize"].items()
                                   if k not in ("norm_reward", "training")})

    ckpt_dir, best_dir, eval_dir, tb_dir = out / "checkpoints", out / "best", out / "eval", out / "tb"
    resumed_from = None
    latest = _latest_checkpoint(ckpt_dir) if resume else None
    if resume and latest is None:
        raise ValueError(f"`resume` needs a checkpoint in {str(ckpt_dir)!r}, found none.")
    if latest is not None:
        resumed_from, steps = latest
        vn = ckpt_dir / f"model_vecnormalize_{steps}_steps.pkl"
        if isinstance(env, VecNormalize) and vn.is_file():
            env = VecNormalize.load(str(vn), env.venv)
        model = cls.load(str(resumed_from), env=env, device="cpu",
                         tensorboard_log=str(tb_dir) if tensorboard else None)
        rb = ckpt_dir / f"model_replay_buffer_{steps}_steps.pkl"
        if hasattr(model, "load_replay_buffer") and rb.is_file():
            model.load_replay_buffer(str(rb))
    else:
        model = cls(_policy(meta["policy"]), env, seed=seed, device="cpu", verbose=verbose,
                    tensorboard_log=str(tb_dir) if tensorboard else None, **model_kwargs)

    eval_cb = EvalCallback(
        eval_env,
        n_eval_episodes=meta["eval_episodes"],
        eval_freq=max(meta["eval_freq"] // n_envs_, 1),  # counted in calls, one per n_envs steps
        log_path=str(eval_dir),
        best_model_save_path=str(best_dir),
        callback_on_new_best=_save_vecnormalize_callback(best_dir),
        deterministic=True,
        verbose=0,
    )
    ckpt_cb = CheckpointCallback(
        save_freq=max(meta["save_freq"] // n_envs_, 1),
        save_path=str(ckpt_dir),
        name_prefix="model",
        save_replay_buffer=hasattr(model, "replay_buffer"),
        save_vecnormalize=meta["normalize"] is not None,
    )
    total = meta["n_timesteps"]
    remaining = max(total - int(model.num_timesteps), 0)
    callbacks = [ckpt_cb, eval_cb]
    schedules, curriculum = _setting_schedules(
        meta, env, total, save_dir=ckpt_dir, save_every=max(meta["save_freq"] // n_envs_, 1),
        resume_steps=None if resumed_from is None else steps)
    callbacks += schedules
    # Written now too, so that checkpoints can be evaluated while training runs.
    _write_config(out, _config(algo, env_id, merged_env_kwargs, seed, n_envs_, total, raw, meta,
                               model, None, resumed_from, model_record, curriculum))
    t0 = time.perf_counter()
    if remaining > 0:
        model.learn(
            total_timesteps=remaining,
            callback=CallbackList([*callbacks, *(extra_callbacks or [])]),
            progress_bar=progress_bar,
            reset_num_timesteps=resumed_from is None,
            tb_log_name=algo,
        )
    train_seconds = time.perf_counter() - t0

    model_path = out / "model.zip"
    model.save(str(model_path))
    vn_path = None
    if isinstance(env, VecNormalize):
        vn_path = out / "vecnormalize.pkl"
        env.save(str(vn_path))
    config = _config(algo, env_id, merged_env_kwargs, seed, n_envs_, total, raw, meta, model,
                     train_seconds, resumed_from, model_record, curriculum)
    config_path = _write_config(out, config)
    eval_log = eval_dir / "evaluations.npz"
    env.close()
    eval_env.close()
    return TrainResult(
        out=out,
        model_path=model_path,
        vecnormalize_path=vn_path,
        config_path=config_path,
        best_dir=best_dir,
        eval_log=eval_log if eval_log.is_file() else None,
        tensorboard_dir=tb_dir,
        num_timesteps=int(model.num_timesteps),
        train_seconds=train_seconds,
        resumed_from=resumed_from,
    )


#: The ``.train.yml`` keys that schedule a setting of the train env while it trains.
SCHEDULE_KEYS = ("authority", "effort_ramp", "effort_adapt")


def _setting_schedules(meta, env, total, *, save_dir, save_every, resume_steps):
    """The entry's schedules over the train env's own settings, and their config.yml record.

    ``authority`` sets the band, ``effort_ramp`` or ``effort_adapt`` the reward's effort
    weight: SB3 callbacks over the native vector env (:mod:`agents.learning.schedule`).

    Returns:
        ``(callbacks, record)``; ``([], None)`` when the entry schedules nothing.
    """
    keys = [k for k in SCHEDULE_KEYS if meta[k] is not None]
    if not keys:
        return [], None
    # optional (the `train` extra): the schedules are SB3 callbacks
    from agents.learning import authority, effort, schedule

    checks = {"authority": authority.check_schedule, "effort_ramp": effort.check_ramp,
              "effort_adapt": effort.check_adapt}
    spec = {k: checks[k](meta[k]) for k in keys}  # every spec is validated before the env is read
    config = schedule.native_env(env, " and ".join(f"`{k}`" for k in keys)).config
    callbacks, record = [], {}
    if "authority" in spec:
        callbacks.append(authority.AuthorityCurriculum(total, **spec["authority"]))
        # The task's band, as the train env was built: the run's env_kwargs keep it, so the
        # model is deployed there (agents.evaluate.MODEL_KEYS).
        record.update(authority.record(spec["authority"], authority.task_band(config)))
    if "effort_ramp" in spec:
        callbacks.append(effort.EffortRamp(total, **spec["effort_ramp"]))
        record.update(effort.record(spec["effort_ramp"], config.effort_weight))
    if "effort_adapt" in spec:
        callbacks.append(effort.EffortAdapt(total, **spec["effort_adapt"], save_dir=save_dir,
                                            save_every=save_every, resume_steps=resume_steps))
        record.update(effort.record_adapt(spec["effort_adapt"], config.effort_weight))
    return callbacks, record


def _model_record(venv) -> dict[str, Any] | None:
    """The env's named model and its overrides (``ModelParams.model_record``), if it has one."""
    try:
        params = venv.get_attr("params", [0])[0]
    except (AttributeError, IndexError):
        return None
    record = getattr(params, "model_record", None)
    return record() if callable(record) else None


def _config(algo, env_id, env_kwargs, seed, n_envs, total, raw, meta, model, train_seconds,
            resumed_from, model_record=None, curriculum=None) -> dict[str, Any]:
    import stable_baselines3  # optional (the `train` extra): SB3 loads only when training
    import torch  # optional (the `train` extra): torch loads only when a model is trained or loaded

    return {
        "algo": algo,
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        # The named model of the env (gear_env.params.PRESETS) and any field changed on top.
        "env_model": model_record,
        "seed": seed,
        "n_envs": n_envs,
        "n_timesteps": total,
        "num_timesteps": int(model.num_timesteps),
        "hyperparams": {k: val for k, val in raw.items() if k != "env_kwargs"},
        "normalize": meta["normalize"] is not None,
        "frame_stack": meta["frame_stack"],  # agents.evaluate.SB3Agent stacks as many
        "train_seconds": None if train_seconds is None else round(train_seconds, 2),
        "resumed_from": str(resumed_from) if resumed_from else None,
        "learned": learned_record(algo, env_kwargs),  # what it read in training (issue 27)
        # A curriculum over the train env's own settings (agents.learning.authority,
        # agents.learning.effort), if any.
        **({"curriculum": curriculum} if curriculum is not None else {}),
        "versions": {"stable_baselines3": stable_baselines3.__version__,
                     "torch": str(torch.__version__), **_sbx_versions(raw),
                     **_contrib_versions(algo)},
    }


def _sbx_versions(raw: Mapping[str, Any]) -> dict[str, str]:
    if raw.get("backend") != "sbx":
        return {}
    import jax  # optional (the `jax` extra): JAX loads only for backend: sbx
    import sbx  # optional (the `jax` extra): SBX loads only for backend: sbx

    return {"sbx": str(sbx.__version__), "jax": str(jax.__version__)}


def _contrib_versions(algo: str) -> dict[str, str]:
    if algo not in ALGO_EXTRAS:
        return {}
    import sb3_contrib  # optional (the `recurrent` extra): sb3-contrib loads only for ppo_lstm

    return {"sb3_contrib": str(sb3_contrib.__version__)}


def _write_config(out: Path, config: Mapping[str, Any]) -> Path:
    path = out / "config.yml"
    with open(path, "w") as fh:
        yaml.safe_dump(_plain(config), fh, sort_keys=False)
    return path


def _plain(obj: Any) -> Any:
    """Convert tuples and numpy scalars so that ``yaml.safe_dump`` accepts them."""
    if isinstance(obj, Mapping):
        return {str(k): _plain(x) for k, x in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(x) for x in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, str):
        return str(obj)  # e.g. torch's TorchVersion, a str subclass yaml rejects
    return obj


def main(argv: list[str] | None = None, *, train_fn=None) -> int:
    """``train.py``: parse the command line, train (``train_fn``, default :func:`train`), report."""
    parser = argparse.ArgumentParser(
        prog="train.py",
        description="Train an SB3 agent on gear_env/HelicalGear-v0 with the hyperparameters "
        "of agents/learning/hyperparams/<algo>.yml.",
    )
    parser.add_argument("--algo", default=DEFAULT_ALGO,
                        help=f"one of {', '.join(ALGOS)} (default {DEFAULT_ALGO}: SAC from scratch "
                             "on the observation-only reward, the best learned agent on suite v1)")
    parser.add_argument("--env", default=DEFAULT_ENV_ID, help="Gymnasium env id")
    parser.add_argument("--env-kwargs", nargs="*", default=[], metavar="KEY=VALUE",
                        help="env constructor keywords, e.g. omega0=1.2 control=damping")
    parser.add_argument("--timesteps", type=int, default=None,
                        help="total budget (default: n_timesteps of the yml entry)")
    parser.add_argument("--n-envs", type=int, default=None, help="vector-env size")
    parser.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    parser.add_argument("--out", required=True, help="run directory")
    parser.add_argument("--hyperparams", nargs="*", default=[], metavar="KEY=VALUE",
                        help="override yml entries, e.g. learning_rate=1e-3")
    parser.add_argument("--conf-file", default=None, help="another yml in the zoo format")
    parser.add_argument("--resume", action="store_true",
                        help="continue a killed run: from the newest checkpoint in "
                             "OUT/checkpoints (DAgger: its last finished round; BC: its saved "
                             "demonstrations)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.add_argument("--no-tensorboard", action="store_true", help="skip TensorBoard logs")
    args = parser.parse_args(argv)
    try:
        v.choice("--algo", args.algo, ALGOS)
        check_env_id(args.env)
        env_kwargs = parse_env_kwargs(args.env_kwargs)
        overrides = parse_env_kwargs(args.hyperparams)
        v.integer_at_least("--seed", args.seed, 0)
        for name in ("timesteps", "n_envs"):
            if getattr(args, name) is not None:
                v.integer_at_least(f"--{name.replace('_', '-')}", getattr(args, name), 1)
        # Build one env first: a bad keyword or value fails here, before torch loads.
        make_env(args.env, env_kwargs).close()
        result = (train_fn or train)(
            args.algo,
            env_id=args.env,
            env_kwargs=env_kwargs,
            out=args.out,
            timesteps=args.timesteps,
            n_envs=args.n_envs,
            seed=args.seed,
            hyperparams=overrides,
            hyperparams_path=args.conf_file,
            resume=args.resume,
            progress_bar=not args.no_progress and sys.stderr.isatty(),
            tensorboard=not args.no_tensorboard,
        )
    except ValueError as exc:
        print(f"train.py: error: {exc}", file=sys.stderr)
        return 2
    print(f"trained {args.algo} for {result.num_timesteps} steps in {result.train_seconds:.1f} s")
    print(f"model:        {result.model_path}")
    if result.vecnormalize_path is not None:
        print(f"vecnormalize: {result.vecnormalize_path}")
    print(f"config:       {result.config_path}")
    print(f"best model:   {result.best_dir}")
    if result.eval_log is not None:
        print(f"eval curve:   {result.eval_log}")
    print(f"checkpoints:  {result.out / 'checkpoints'}")
    print(f"tensorboard:  {result.tensorboard_dir}")
    return 0
