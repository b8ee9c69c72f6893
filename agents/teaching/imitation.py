"""Behaviour cloning and DAgger of a classical teacher into an SB3 policy (``imitation``).

``bc-ogy``, ``dagger-ogy`` and ``dagger-lqr`` (``agents.learning.learned.LEARNED``) train
with the ``imitation`` library's ``bc.BC`` and ``dagger.SimpleDAggerTrainer`` on the
student's SB3 ``ActorCriticPolicy`` (PPO's ``MlpPolicy``, so that PPO can fine-tune it),
and save it as a PPO ``model.zip`` with ``config.yml``, the layout of ``train.py``'s
runs, so that ``agents.evaluate --agent sb3:DIR`` and ``agents.benchmark`` load and judge
it in the closed loop.

- **BC**: the teacher runs ``n_timesteps`` env-steps on the train split
  (``imitation.data.rollout``); the student fits its actions (the Gaussian policy's
  log-likelihood of the teacher's action, ``bc_epochs`` epochs).
- **DAgger** (Ross et al. 2011): rounds of ``round_steps`` env-steps in which the env is
  driven by the teacher with probability β and by the student otherwise (β falls
  linearly from 1 to 0 over ``rampdown_rounds`` rounds), the teacher labels every visited
  observation, and the student is refitted on all labels so far, up to ``n_timesteps``.
  The teacher (:class:`agents.teaching.demos.TeacherPolicy`) is fed the observation
  stream of the student's own rollout, which a stateful observation-only teacher
  (``ogy-delay``'s delay line of applied actions) needs; ``lqr`` reads each sub-env's
  true state instead.
- **Memory** (``frame_stack: k``): the student reads the last k observations (SB3's
  ``VecFrameStack``; ``SB3Agent`` stacks them the same way at deployment), for the
  partially observed splits such as Sensing.

Hyperparameters: ``agents/learning/hyperparams/<name>.yml`` (zoo format, keyed by env
id): ``n_timesteps`` (env-steps of teacher or DAgger rollouts), ``n_envs``,
``policy_kwargs``, ``env_kwargs``, and under ``imitation``: ``bc_epochs``,
``batch_size``, ``learning_rate``, ``round_steps``, ``rampdown_rounds``,
``frame_stack``, ``teacher_kwargs``.

Install: ``imitation`` 1.0.1 declares ``gymnasium~=0.29`` and ``stable-baselines3~=2.2.1``,
which the project's Gymnasium 1.x / SB3 2.9 line excludes, so pip cannot install it with
its pins; its BC and DAgger run on both lines (checked), installed as
``pip install 'gear-env[imitation]'`` (datasets and jsonpickle: what the modules ``bc``
and ``dagger`` import beyond torch, tqdm and SB3), then ``pip install --no-deps imitation``.
:data:`INSTALL` is the one line a user gets when it is missing.

Resume (``train(..., resume=True)``, ``train.py --resume``): a killed run continues from
what it last finished, as an SB3 run continues from its newest checkpoint.

- **DAgger** saves, after every round, the student's weights, BC's optimizer, the round
  number (β's schedule), the labels counted so far, DAgger's generator and torch's
  generator (BC's batch order) to ``DIR/dagger/resume.pt``, atomically; the round's labels
  are the library's own files in ``DIR/dagger/demos/round-NNN``. A resumed run drops the
  files of the round that was cut short, refits from the same state and collects the
  rounds still owed. Its sub-envs restart their episode streams from a seed drawn from
  (``seed``, round): the labels it adds are new episodes, not a replay of round 0's, and
  the run is not bit-identical to one that was never killed (neither is SB3's resume,
  whose envs restart too).
- **BC** saves the teacher's demonstrations to ``DIR/bc_demos`` (``imitation``'s
  ``serialize``) before it fits: a resumed run reuses them and refits (the fit is the
  short part).

``agents.benchmark`` does not resume a job: it removes a killed run's directory and trains
it again, so a job's result never depends on where it was killed. The learning curve of
an imitation run is its final point.
"""

from __future__ import annotations

import importlib.util
import io
import os
import shutil
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from agents.envs import check_env_id, check_env_kwargs
from agents.learning import training, zoo
from agents.learning.learned import learned_agent, learned_record
from agents.teaching.demos import make_teacher, make_teacher_venv
from gear_env import _validate as v
from gear_env.parallel import atomic_write_bytes

#: How to install the optional ``imitation`` library (its pins exclude gymnasium 1.x).
INSTALL = ("pip install 'gear-env[imitation]' && pip install --no-deps imitation (imitation "
           "1.0.1 pins gymnasium~=0.29 and stable-baselines3~=2.2.1, so it installs without its "
           "declared deps; the extra brings what its bc and dagger modules import)")
#: DAgger's resume state, in the run's ``dagger`` directory (module docstring).
RESUME_FILE = "resume.pt"
#: BC's demonstrations, in the run directory (``imitation.data.serialize``).
BC_DEMOS = "bc_demos"
#: Keys of a yml entry's ``imitation`` mapping, with defaults.
DEFAULTS = {"bc_epochs": 10, "batch_size": 256, "learning_rate": 1e-3, "round_steps": 2048,
            "rampdown_rounds": 4, "frame_stack": 1, "teacher_kwargs": {}}


def imitation_available() -> bool:
    """Whether the ``imitation`` library imports (installed as :data:`INSTALL` says)."""
    return importlib.util.find_spec("imitation") is not None


def check_imitation(algo: str) -> None:
    """Raise the one-line install hint when ``imitation`` is missing."""
    if not imitation_available():
        raise ValueError(f"`algo` {algo!r} needs the optional library imitation, which is not "
                         f"installed: {INSTALL}.")


def imitation_settings(raw: Mapping[str, Any]) -> dict[str, Any]:
    """The entry's ``imitation`` mapping over :data:`DEFAULTS`, validated."""
    given = dict(raw.get("imitation") or {})
    for key in given:
        if key not in DEFAULTS:
            raise ValueError(f"`imitation` key {key!r} is unknown; expected one of "
                             f"{', '.join(DEFAULTS)}.")
    s = {**DEFAULTS, **given}
    for key in ("bc_epochs", "batch_size", "round_steps", "rampdown_rounds", "frame_stack"):
        s[key] = v.integer_at_least(key, s[key], 1)
    s["learning_rate"] = v.positive("learning_rate", float(s["learning_rate"]))
    s["teacher_kwargs"] = dict(s["teacher_kwargs"] or {})
    return s


class _ResetTeacher:
    """Tell the teacher when its vector env is reset (a new rollout's episodes begin)."""

    @staticmethod
    def wrap(venv, teacher):
        from stable_baselines3.common.vec_env import VecEnvWrapper  # optional: the `train` extra

        class ResetTeacher(VecEnvWrapper):
            def reset(self):
                teacher.reset_episodes()
                return self.venv.reset()

            def step_wait(self):
                return self.venv.step_wait()

        return ResetTeacher(venv)


def _checkpointed_dagger():
    """``SimpleDAggerTrainer`` that writes :data:`RESUME_FILE` after every round."""
    from imitation.algorithms import dagger  # optional (see INSTALL): only these agents

    class CheckpointedDAgger(dagger.SimpleDAggerTrainer):
        def extend_and_update(self, bc_train_kwargs=None):
            round_num = super().extend_and_update(bc_train_kwargs)
            _save_round(self)
            return round_num

    return CheckpointedDAgger


def _save_round(dag) -> None:
    import torch  # optional (the `train` extra)

    state = {"round_num": int(dag.round_num), "steps": int(sum(len(t) for t in dag._all_demos)),
             "policy": dag.bc_trainer.policy.state_dict(),
             "optimizer": dag.bc_trainer.optimizer.state_dict(),
             "rng": dag.rng.bit_generator.state, "torch_rng": torch.get_rng_state()}
    buf = io.BytesIO()
    torch.save(state, buf)
    atomic_write_bytes(Path(dag.scratch_dir) / RESUME_FILE, buf.getvalue())


def _restore_round(dag, path: Path) -> int:
    """Load :data:`RESUME_FILE` into ``dag``; drop later rounds' files. Returns its labels."""
    import torch  # optional (the `train` extra)

    state = torch.load(path, map_location="cpu", weights_only=True)
    dag.bc_trainer.policy.load_state_dict(state["policy"])
    dag.bc_trainer.optimizer.load_state_dict(state["optimizer"])
    dag.rng.bit_generator.state = state["rng"]
    torch.set_rng_state(state["torch_rng"])
    dag.round_num = state["round_num"]
    for d in (Path(dag.scratch_dir) / "demos").glob("round-*"):
        if int(d.name.split("-")[1]) >= dag.round_num:  # a round cut short: its files go
            shutil.rmtree(d)
    return int(state["steps"])


def train_imitation(
    algo: str,
    *,
    env_id: str,
    env_kwargs: Mapping[str, Any] | None = None,
    out: str | os.PathLike,
    timesteps: int | None = None,
    n_envs: int | None = None,
    seed: int = 0,
    hyperparams: Mapping[str, Any] | None = None,
    hyperparams_path: str | os.PathLike | None = None,
    resume: bool = False,
    progress_bar: bool = False,
    torch_threads: int = 1,
    verbose: int = 0,
) -> training.TrainResult:
    """Train ``bc-ogy``, ``dagger-ogy`` or ``dagger-lqr``; save it as ``train.py`` does.

    Args:
        algo: A learned agent whose method is "bc" or "dagger".
        env_id: The train split (its yml entry supplies the defaults).
        env_kwargs: Env keywords over the entry's.
        out: Run directory.
        timesteps: Env-steps of teacher (BC) or DAgger rollouts; default ``n_timesteps``.
        n_envs: Sub-envs; default the entry's.
        seed: Seeds torch, the sub-envs (``seed + i``) and DAgger's β draws.
        hyperparams: Overrides of entry keys (``imitation`` replaces the whole mapping).
        hyperparams_path: Another yml in the zoo format.
        resume: Continue a killed run in ``out`` (module docstring): DAgger from its last
            finished round, BC from its saved demonstrations.
        progress_bar: imitation's progress bars.
        torch_threads: ``torch.set_num_threads``.
        verbose: SB3 verbosity of the PPO holder.

    Returns:
        A ``TrainResult`` (``eval_log`` None, ``best_dir`` the final model's directory).
    """
    agent = learned_agent(algo)
    if agent.method not in ("bc", "dagger"):
        raise ValueError(f"`algo` must be an imitation agent (bc or dagger), got {algo!r}.")
    check_imitation(algo)
    import torch  # optional (the `train` extra): torch loads only when a model is trained
    from imitation.algorithms import bc, dagger  # optional (see INSTALL): only these agents
    from imitation.data import rollout, serialize  # optional (see INSTALL): only these agents
    from imitation.util import logger as imit_logger  # optional (see INSTALL)
    from stable_baselines3.common.utils import set_random_seed  # optional (the `train` extra)

    if not progress_bar:
        import datasets  # imported by imitation's DAgger (its round files): quiet bars

        datasets.disable_progress_bars()

    check_env_id(env_id)
    seed = v.integer_at_least("seed", seed, 0)
    raw = zoo.load_hyperparams(algo, env_id, path=hyperparams_path)
    raw.update(dict(hyperparams or {}))
    if timesteps is not None:
        raw["n_timesteps"] = v.integer_at_least("timesteps", timesteps, 1)
    if n_envs is not None:
        raw["n_envs"] = v.integer_at_least("n_envs", n_envs, 1)
    merged = {**dict(raw.get("env_kwargs") or {}), **dict(env_kwargs or {})}
    raw["env_kwargs"] = merged
    check_env_kwargs(env_id, merged)
    total = v.integer_at_least("n_timesteps", float(raw.get("n_timesteps", 0)), 1)
    n = v.integer_at_least("n_envs", raw.get("n_envs", 1), 1)
    s = imitation_settings(raw)
    policy_kwargs = zoo._eval_python("policy_kwargs", raw.get("policy_kwargs")) or {}
    out = Path(out)
    saved = out / "dagger" / RESUME_FILE if agent.method == "dagger" else out / BC_DEMOS
    if resume and not saved.exists():
        raise ValueError(f"`resume` needs the saved state of a killed {algo} run, "
                         f"{str(saved)!r}, found none.")
    out.mkdir(parents=True, exist_ok=True)
    if not resume:  # a new run: DAgger refuses round files of an earlier one
        shutil.rmtree(out / "dagger", ignore_errors=True)
        shutil.rmtree(out / BC_DEMOS, ignore_errors=True)
    torch.set_num_threads(v.integer_at_least("torch_threads", torch_threads, 1))
    set_random_seed(seed)
    rng = np.random.default_rng(seed)

    venv = make_teacher_venv(env_id, merged, n, seed, frame_stack=s["frame_stack"])
    teacher = make_teacher(agent.teacher, venv, env_id=env_id, env_kwargs=merged,
                           options=s["teacher_kwargs"])
    venv = _ResetTeacher.wrap(venv, teacher)
    holder = training.algo_class(algo)(raw.get("policy", "MlpPolicy"), venv, seed=seed,
                                       device="cpu", verbose=verbose, n_steps=16,
                                       batch_size=16, policy_kwargs=policy_kwargs)
    log = imit_logger.configure(folder=str(out / "log"), format_strs=["csv"])
    trainer = bc.BC(observation_space=venv.observation_space, action_space=venv.action_space,
                    policy=holder.policy, rng=rng, batch_size=s["batch_size"],
                    optimizer_kwargs={"lr": s["learning_rate"]}, device="cpu",
                    custom_logger=log)
    fit = {"n_epochs": s["bc_epochs"], "log_rollouts_venv": None, "progress_bar": progress_bar}
    t0 = time.perf_counter()
    resumed_from = saved if resume else None
    if agent.method == "bc":
        if resume:
            trajs = serialize.load(saved)
        else:
            trajs = rollout.generate_trajectories(
                teacher, venv, rollout.make_sample_until(min_timesteps=total, min_episodes=n),
                rng=rng, deterministic_policy=True)
            tmp = out / f".{BC_DEMOS}.tmp"  # written whole, then renamed: never half a file
            shutil.rmtree(tmp, ignore_errors=True)
            serialize.save(tmp, trajs)
            os.replace(tmp, saved)
        steps = sum(len(t) for t in trajs)
        trainer.set_demonstrations(rollout.flatten_trajectories(trajs))
        trainer.train(**fit)
    else:
        dag = _checkpointed_dagger()(
            venv=venv, scratch_dir=str(out / "dagger"), expert_policy=teacher,
            bc_trainer=trainer, rng=rng, custom_logger=log,
            beta_schedule=dagger.LinearBetaSchedule(s["rampdown_rounds"]))
        done = _restore_round(dag, saved) if resume else 0
        if resume:  # new episodes for the rounds still owed (module docstring)
            venv.seed(int(np.random.SeedSequence([seed, dag.round_num]).generate_state(1)[0]))
        if done < total:
            dag.train(total - done, rollout_round_min_episodes=n,
                      rollout_round_min_timesteps=s["round_steps"], bc_train_kwargs=fit)
        steps = sum(len(t) for t in dag._all_demos) if dag._all_demos else done
    seconds = time.perf_counter() - t0
    holder.num_timesteps = steps
    model_path = out / "model.zip"
    holder.save(str(model_path))
    import imitation  # optional (see INSTALL); its version goes into config.yml
    import stable_baselines3  # optional (the `train` extra)

    config = {
        "algo": algo, "env_id": env_id, "env_kwargs": merged,
        "env_model": training._model_record(venv), "seed": seed, "n_envs": n,
        "n_timesteps": total, "num_timesteps": steps,
        "hyperparams": {k: x for k, x in raw.items() if k != "env_kwargs"},
        "normalize": False, "frame_stack": s["frame_stack"],
        "learned": learned_record(algo, merged),
        "train_seconds": round(seconds, 2),
        "resumed_from": None if resumed_from is None else str(resumed_from),
        "versions": {"stable_baselines3": stable_baselines3.__version__,
                     "torch": str(torch.__version__), "imitation": imitation.__version__},
    }
    config_path = training._write_config(out, config)
    venv.close()
    return training.TrainResult(
        out=out, model_path=model_path, vecnormalize_path=None, config_path=config_path,
        best_dir=out, eval_log=None, tensorboard_dir=out / "tb", num_timesteps=steps,
        train_seconds=seconds, resumed_from=resumed_from)


__all__ = ["DEFAULTS", "INSTALL", "check_imitation", "imitation_available", "imitation_settings",
           "train_imitation"]

