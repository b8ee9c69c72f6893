"""Agents by name and ``python -m agents.evaluate``: one evaluation protocol for all.

    python -m agents.evaluate --agent {no-control,random,static-detuning,max-damping,
        delayed-feedback,best-constant,ogy-delay,extremum-seeking,ogy,ogy-saturated,lqr,
        oracle,constant:A,sb3:DIR}
        --env gear_env/HelicalGear-v0 [--env-kwargs omega0=1.2 variance=0.00522 ...]
        [--agent-kwargs grid=11 ...] --episodes N --seed S [--json] [--plot out.png]

This module sits above the controllers and the learning layer: :func:`parse_agent`
turns a name into an agent (every controller of ``agents.controllers``, or a trained
model through :class:`SB3Agent`), and the CLI scores it with
:func:`agents.evaluation.scores.evaluate` (the many-seed score over the closed-loop
judge, :mod:`agents.evaluation.judge`). Code that already holds an agent, a controller
or a plain callable ``obs -> action`` calls ``agents.evaluation.scores.evaluate``
directly.

``ogy``, ``ogy-saturated``, ``lqr`` and ``oracle`` are privileged ceilings
(``agents.controllers.ceilings``): they read the env's true 14-state, and the oracle the episode's
true plant.

Episode i is ``env.reset(seed=S + i)``; the default seed is a suite id's ``eval_seed``,
else ``agents.envs.HELD_OUT_SEED``. With ``--json`` the last line of stdout is one JSON
object, ``EvaluationResult.to_dict()`` (see :mod:`agents.evaluation.scores`).
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import pickle
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from agents.controllers import CONTROLLER_NAMES, PRIVILEGED_NAMES, EnvInfo, make_controller
from agents.envs import (
    DEFAULT_ENV_ID,
    HELD_OUT_SEED,
    RECURRENT_ALGOS,
    check_env_id,
    make_env,
    parse_env_kwargs,
)
from agents.evaluation.judge import Episode
from agents.evaluation.scores import JSON_KEYS, EvaluationResult, evaluate
from agents.learning.training import algo_class
from agents.learning.zoo import wrapper_specs
from gear_env import _validate as v
from gear_env import dynamics as dyn
from gear_env import suite
from gear_env.analysis.plotting import pyplot, save_figure

__all__ = ["MODEL_KEYS", "TUNED_ON_TRAIN", "EvaluationResult", "SB3Agent", "evaluate", "main",
           "parse_agent", "plot_episode"]

# Env keywords that define a model's observation and action; an ``sb3:DIR`` agent is
# evaluated with its training values of these unless ``--env-kwargs`` says otherwise.
MODEL_KEYS = ("control", "history", "periods_per_step", "steps_per_period", "max_detuning",
              "max_damping", "dispersion_window")

# Observation-only baselines that tune on the train split of the env they are given.
TUNED_ON_TRAIN = ("best-constant", "ogy-delay")
#: The controllers that take ``--agent-kwargs`` (their keyword options).
OPTION_AGENTS = (*TUNED_ON_TRAIN, "extremum-seeking", "lqr-ekf")



class SB3Agent:
    """A trained SB3 model from a ``train.py`` directory, with its VecNormalize statistics.

    ``predict`` normalises the observation the way the training env did (when
    ``vecnormalize.pkl`` exists) and calls the model's ``predict``.

    A recurrent model (``ppo_lstm``, sb3-contrib's RecurrentPPO) keeps its LSTM state
    between steps: ``predict(obs)`` without ``state`` and ``episode_start`` carries it
    from one call to the next, and :meth:`reset` (which the closed-loop judge calls
    before each episode) starts it again from zeros. Passing ``state`` or
    ``episode_start`` is SB3's own protocol (``evaluate_policy``'s): the state given is
    used and returned, and the one kept is left alone.

    Args:
        path: A run directory (``model.zip``, optional ``vecnormalize.pkl``,
            ``config.yml``), its ``best/`` subdirectory, or a model zip.
    """

    name = "sb3"
    # A torch policy: a stochastic draw is repeated for the closed-loop judge's twin from
    # the same torch RNG state (agents.evaluation.judge), and the twin shares the network
    # (for_twin): a feed-forward one as it is, a recurrent one with its own LSTM state.
    torch_policy = True

    def __init__(self, path: str | os.PathLike):
        p = Path(path)
        zip_path = p if p.suffix == ".zip" else p / "model.zip"
        if not zip_path.is_file():
            best = p / "best" / "best_model.zip"
            zip_path = best if best.is_file() else zip_path
        if not zip_path.is_file():
            raise ValueError(f"`--agent sb3:DIR` needs DIR/model.zip, got {str(path)!r}.")
        run_dir = zip_path.parent  # DIR, DIR/best or DIR/checkpoints
        cfg_file = run_dir / "config.yml"
        if not cfg_file.is_file() and (run_dir.parent / "config.yml").is_file():
            cfg_file = run_dir.parent / "config.yml"
        self.config: dict[str, Any] = {}
        if cfg_file.is_file():
            with open(cfg_file) as fh:
                self.config = yaml.safe_load(fh) or {}
        algo = self.config.get("algo")
        if algo is None:
            raise ValueError(f"`--agent sb3:DIR` needs DIR/config.yml (from train.py), got {str(path)!r}.")
        backend = (self.config.get("hyperparams") or {}).get("backend", "sb3")
        self.model = algo_class(algo, backend).load(str(zip_path), device="cpu")
        self.obs_norm = None
        vn = run_dir / "vecnormalize.pkl"
        m = re.fullmatch(r"model_(\d+)_steps\.zip", zip_path.name)
        if m:  # a CheckpointCallback checkpoint: its own statistics
            vn = zip_path.parent / f"model_vecnormalize_{m.group(1)}_steps.pkl"
        if vn.is_file():
            with open(vn, "rb") as fh:
                self.obs_norm = pickle.load(fh)  # VecNormalize without its venv
        self.path = zip_path
        self.name = f"sb3:{algo}"
        self.recurrent = algo in RECURRENT_ALGOS
        # A student with memory (agents.teaching.imitation, frame_stack: k) reads the last k
        # observations, stacked as SB3's VecFrameStack did in training (zeros before the
        # episode's first observation, oldest first).
        self.frame_stack = int(self.config.get("frame_stack") or 1)
        # A training wrapper that changes what the policy reads or does (a residual on a
        # base controller, a privileged critic's input) says how the saved policy acts on
        # the env's observation: its `deployment`, rebuilt here from config.yml.
        self.deployment = None
        for cls, kwargs in wrapper_specs((self.config.get("hyperparams") or {})
                                         .get("vec_env_wrapper")):
            if hasattr(cls, "deployment"):
                self.deployment = cls.deployment(self, **kwargs)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode: a recurrent policy's LSTM state back to zeros.

        A feed-forward policy has nothing to reset (it is deterministic given the
        observation).
        """
        self.lstm_state = None  # the LSTM state carried by predict(obs), None = zeros
        self.episode_start = True
        self.frames = None  # the stacked observations of frame_stack > 1, None = zeros
        if getattr(self, "deployment", None) is not None:
            self.deployment.reset()

    def normalize(self, obs):
        """The observation as the policy saw it in training (VecNormalize's statistics)."""
        if self.obs_norm is not None and self.obs_norm.norm_obs:
            return self.obs_norm.normalize_obs(obs)
        return obs

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """SB3's protocol, on raw env observations; a recurrent policy's state carried.

        Returns:
            ``(action, state)``: the next LSTM state for a recurrent policy, else None.
        """
        if self.deployment is not None:
            return self.deployment.predict(observation, deterministic=deterministic)
        obs = np.asarray(observation, dtype=np.float32)
        if self.frame_stack > 1:
            if self.frames is None or self.frames.shape[:-1] != obs.shape[:-1]:
                self.frames = np.zeros((*obs.shape[:-1], obs.shape[-1] * self.frame_stack),
                                       dtype=np.float32)
            # rebinds, never writes in place: a twin's shallow copy keeps its own frames
            self.frames = np.concatenate([self.frames[..., obs.shape[-1]:], obs], axis=-1)
            obs = self.frames
        obs = self.normalize(obs)
        if not self.recurrent or state is not None or episode_start is not None:
            return self.model.predict(obs, state=state, episode_start=episode_start,
                                      deterministic=deterministic)
        n = 1 if obs.ndim == 1 else obs.shape[0]
        action, self.lstm_state = self.model.predict(
            obs, state=self.lstm_state, episode_start=np.full(n, self.episode_start),
            deterministic=deterministic)
        self.episode_start = False
        return action, self.lstm_state

    def for_twin(self, env) -> SB3Agent:
        """The agent that acts on the closed-loop judge's twin ``env``.

        A feed-forward policy is stateless between steps: itself. A recurrent one: a
        shallow copy sharing the network, with its own LSTM state (a copy of this one's
        now), so that the twin's steps do not advance the main episode's memory.
        """
        if self.deployment is not None:  # e.g. a residual's base controller: its own copy
            twin = copy.copy(self)
            twin.deployment = self.deployment.for_twin(twin)
            return twin
        if not self.recurrent and self.frame_stack == 1:
            return self
        return copy.copy(self)  # predict rebinds .lstm_state and .frames, never writes into them

    def describe(self) -> dict[str, Any]:
        """Settings for the results page."""
        out = {"name": self.name, "path": str(self.path)}
        if self.deployment is not None:
            out.update(self.deployment.describe())
        return out


def parse_agent(spec: str, env, **options):
    """Build the agent named by ``--agent`` for ``env``.

    Args:
        spec: A controller name, ``constant:A[,B]`` or ``sb3:DIR``.
        env: The evaluation env (its layout configures the controllers).
        **options: Controller options (``gain``, ``delay``, ``seed``).

    Returns:
        An object with SB3's ``predict`` protocol.
    """
    spec = str(spec)
    if spec.startswith("sb3:"):
        return SB3Agent(spec[4:])
    info = EnvInfo.from_env(env)
    if spec.startswith("constant:"):
        try:
            action = [float(s) for s in spec[len("constant:"):].split(",")]
        except ValueError:
            raise ValueError(f"`--agent` constant:A needs numbers, got {spec!r}.") from None
        return make_controller("constant", info, action=action)
    if spec not in CONTROLLER_NAMES or spec == "constant":
        names = ", ".join(n for n in CONTROLLER_NAMES if n != "constant")
        raise ValueError(f"`--agent` must be one of {names}, constant:A or sb3:DIR, got {spec!r}.")
    if spec in PRIVILEGED_NAMES or spec in TUNED_ON_TRAIN:
        # privileged: reads the env's true 14-state; tuned: runs the env's train split
        return make_controller(spec, info, env=env, **options)
    if spec in OPTION_AGENTS:
        return make_controller(spec, info, **options)
    allowed = {"random": ("seed",), "delayed-feedback": ("gain", "delay")}.get(spec, ())
    return make_controller(spec, info, **{k: x for k, x in options.items() if k in allowed})


def _episode_history(x0, omegas, delta_xi, params, steps_per_period):
    """Dense x13 history and Poincaré points over the recorded periods (kernel calls)."""
    n = int(steps_per_period)
    x = np.array(x0, dtype=np.float64)
    taus, xs, pts = [], [], []
    t0 = 0.0
    # Δξ may change every period, so the history is built period by period.
    for k in range(omegas.shape[0]):
        p = params.replace(delta_xi=float(delta_xi[k])) if delta_xi[k] else params
        tau, X = dyn.time_history(x, omegas[k:k + 1], params=p, steps_per_period=n)
        taus.append(tau[:-1] + t0)
        xs.append(X[:-1, dyn.X13])
        t0 += tau[-1]
        x = X[-1].copy()
        pts.append(x[[dyn.X13, dyn.X14]])
    return np.concatenate(taus), np.concatenate(xs), np.array(pts)


def plot_episode(episode: Episode, params, steps_per_period: int, path, *, title: str = ""):
    """Figure: Poincaré points and x13 with and without the agent, from the same noise.

    The uncontrolled twin starts from the same warm-up state and sees the same Δω_k
    around the nominal ω0, without the agent's detuning or damping.

    Args:
        episode: A recorded :class:`Episode`.
        params: The env's ``ModelParams``.
        steps_per_period: RK4 steps per period.
        path: Output PNG.
        title: Figure title.

    Returns:
        The path written.
    """
    plt = pyplot()

    free_om = episode.omega0 + episode.delta_omega
    zero = np.zeros_like(free_om)
    t_c, x_c, p_c = _episode_history(episode.x0, episode.omegas, episode.delta_xi, params,
                                     steps_per_period)
    t_f, x_f, p_f = _episode_history(episode.x0, free_om, zero, params, steps_per_period)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    ax = axes[0]
    ax.plot(p_f[:, 0], p_f[:, 1], ".", ms=3, color="tab:red", alpha=0.6, label="without agent")
    ax.plot(p_c[:, 0], p_c[:, 1], ".", ms=4, color="tab:blue", label="with agent")
    ax.set_xlabel("x13 (Poincaré, θ ≡ 0)")
    ax.set_ylabel("x14")
    ax.legend(loc="best", fontsize=8)
    ax.set_title("Poincaré points")
    ax = axes[1]
    last = min(40, episode.omegas.shape[0]) * int(steps_per_period)
    ax.plot(t_f[-last:], x_f[-last:], color="tab:red", lw=0.8, alpha=0.7, label="without agent")
    ax.plot(t_c[-last:], x_c[-last:], color="tab:blue", lw=0.8, label="with agent")
    ax.set_xlabel("τ")
    ax.set_ylabel("x13")
    ax.set_title("x13, last 40 mesh periods")
    ax.legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, 90, make_parent=True)


def build_parser():
    """The ``python -m agents.evaluate`` argument parser."""
    names = ", ".join(n for n in CONTROLLER_NAMES if n != "constant")
    p = argparse.ArgumentParser(
        prog="python -m agents.evaluate",
        description="Score a trained SB3 model or a classical controller on "
        "gear_env/HelicalGear-v0 over seeded, held-out episodes.",
    )
    p.add_argument("--agent", required=True, help=f"{names}, constant:A[,B] or sb3:DIR")
    p.add_argument("--env", default=DEFAULT_ENV_ID, help="Gymnasium env id")
    p.add_argument("--env-kwargs", nargs="*", default=[], metavar="KEY=VALUE",
                   help="env keywords, e.g. omega0=1.2 variance=0.00522 control=damping")
    p.add_argument("--episodes", type=int, default=10, help="episodes (default 10)")
    p.add_argument("--seed", type=int, default=None,
                   help=f"first episode seed (default: a suite id's eval_seed, else "
                        f"{HELD_OUT_SEED}; held out from training)")
    p.add_argument("--gain", type=float, default=None, help="delayed-feedback gain K")
    p.add_argument("--delay", type=int, default=None, help="delayed-feedback delay p")
    p.add_argument("--agent-kwargs", nargs="*", default=[], metavar="KEY=VALUE",
                   help="options of best-constant, ogy-delay, extremum-seeking or lqr-ekf, e.g. "
                        "grid=11 episodes=3 (Python literals or plain strings)")
    p.add_argument("--stochastic", action="store_true",
                   help="sample SB3 actions instead of the deterministic policy")
    p.add_argument("--json", action="store_true",
                   help="print the summary as one JSON object on the last line")
    p.add_argument("--plot", default=None, metavar="OUT.png",
                   help="figure of the first episode with and without the agent")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m agents.evaluate``."""
    args = build_parser().parse_args(argv)
    try:
        check_env_id(args.env)
        env_kwargs = parse_env_kwargs(args.env_kwargs)
        if str(args.agent).startswith("sb3:"):
            import torch  # optional (the `train` extra): only an sb3:DIR agent needs it

            # One observation at a time through a small network: torch's intra-op threads
            # only cost, most of all on a shared machine (a 64-unit LSTM step of ppo_lstm
            # measured 0.22 ms on one thread and 24-36 ms on two at load 4 on 2 cores).
            torch.set_num_threads(1)
            # The model only makes sense on the observation and action it was trained on.
            trained = SB3Agent(args.agent[4:]).config.get("env_kwargs") or {}
            env_kwargs = {**{k: x for k, x in trained.items() if k in MODEL_KEYS}, **env_kwargs}
        episodes = v.integer_at_least("--episodes", args.episodes, 1)
        if args.seed is None:
            is_suite = args.env in {x.id for x in suite.SPLITS}
            args.seed = suite.get(args.env).eval_seed if is_suite else HELD_OUT_SEED
        seed = v.integer_at_least("--seed", args.seed, 0)
        env = make_env(args.env, env_kwargs)
        options = {k: getattr(args, k) for k in ("gain", "delay") if getattr(args, k) is not None}
        if args.agent_kwargs:
            if args.agent not in OPTION_AGENTS:
                raise ValueError(f"`--agent-kwargs` applies to {', '.join(OPTION_AGENTS)}, got "
                                 f"agent {args.agent!r}.")
            try:
                options.update(parse_env_kwargs(args.agent_kwargs))
            except ValueError:
                raise ValueError(f"`--agent-kwargs` items must look like KEY=VALUE (e.g. "
                                 f"grid=11), got {args.agent_kwargs!r}.") from None
        agent = parse_agent(args.agent, env, **options)
        result = evaluate(agent, env=env, episodes=episodes, seed=seed,
                          deterministic=not args.stochastic,
                          progress=not args.no_progress and sys.stderr.isatty())
        if args.plot:
            u = env.unwrapped
            ep0 = result.per_episode[0]
            plot_episode(ep0, ep0.params or u.params, u.steps_per_period, args.plot,
                         title=f"{args.agent} at {env_kwargs or 'env defaults'}, seed {seed}")
    except ValueError as exc:
        print(f"agents.evaluate: error: {exc}", file=sys.stderr)
        return 2
    summary = result.to_dict()
    if args.env in {x.id for x in suite.SPLITS} and not env_kwargs:
        # A suite id as registered: its score against the published references.
        summary["normalized_score"] = suite.normalized_score(args.env, result.regular_fraction)
    if args.plot:
        print(f"figure: {args.plot}")
    if args.json:
        print(json.dumps(summary, allow_nan=False))
    else:
        for key in (*JSON_KEYS, "normalized_score"):
            if key in summary:
                print(f"{key:>26}: {summary[key]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
