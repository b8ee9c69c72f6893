"""``rlpd-ogy``: SAC with ``ogy-delay``'s demonstrations as half of every batch (RLPD).

Ball, Smith, Kostrikov and Levine (2023), "Efficient Online Reinforcement Learning with
Offline Data": off-policy RL from scratch whose every batch draws half its transitions
from prior data (symmetric sampling). Here the prior data are demonstrations of the
observation-only teacher ``ogy-delay`` on the train split, with the run's own reward
(``env_kwargs``: ``reward="return"`` in the shipped yml, observation-only, so the
training stays ``"observation"``). The rest is SAC as ``train("sac")`` runs it, through
SB3's extension point: ``replay_buffer_class=agents.learning.buffers.DemoMixReplayBuffer``
with the demonstrations in ``replay_buffer_kwargs``. RLPD's other choices (layer norm in
the critics, a critic ensemble, a high update-to-data ratio) are not added: this
measures the demonstrations' effect on the shipped SAC entry.

yml keys under ``rlpd``: ``demo_episodes`` (teacher episodes, default 16),
``demo_fraction`` (0.5), ``teacher_kwargs`` (options of ``ogy-delay``). The teacher's
episodes use seeds ``DEMO_SEED_OFFSET + seed + i``, apart from training's and the
held-out evaluation seeds.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

from agents.envs import check_env_id
from agents.learning import training, zoo
from agents.learning.buffers import DemoMixReplayBuffer
from agents.learning.learned import learned_agent
from agents.teaching.demos import collect_demos, make_teacher, make_teacher_venv
from gear_env import _validate as v

#: Seeds of the teacher's demonstration episodes: seed + DEMO_SEED_OFFSET + i (training
#: uses seed + i, its EvalCallback 500,000 + seed, the held-out evaluation 1,000,000 on).
DEMO_SEED_OFFSET = 250_000
DEFAULTS = {"demo_episodes": 16, "demo_fraction": 0.5, "teacher_kwargs": {}}


def rlpd_settings(raw: Mapping[str, Any]) -> dict[str, Any]:
    """The entry's ``rlpd`` mapping over :data:`DEFAULTS`, validated."""
    given = dict(raw.get("rlpd") or {})
    for key in given:
        if key not in DEFAULTS:
            raise ValueError(f"`rlpd` key {key!r} is unknown; expected one of {', '.join(DEFAULTS)}.")
    s = {**DEFAULTS, **given}
    s["demo_episodes"] = v.integer_at_least("demo_episodes", s["demo_episodes"], 1)
    s["demo_fraction"] = v.in_range("demo_fraction", float(s["demo_fraction"]), 0.0, 1.0)
    s["teacher_kwargs"] = dict(s["teacher_kwargs"] or {})
    return s


def train_rlpd(algo: str, *, env_id: str, env_kwargs: Mapping[str, Any] | None = None,
               out: str | os.PathLike, seed: int = 0,
               hyperparams: Mapping[str, Any] | None = None,
               hyperparams_path: str | os.PathLike | None = None, **train_kwargs):
    """Collect the teacher's demonstrations, then ``training.train`` SAC on the mixed buffer.

    Args:
        algo: A learned agent whose method is "rlpd".
        env_id: The train split.
        env_kwargs: Env keywords over the entry's (the demonstrations use the same).
        out: Run directory.
        seed: Training seed (the demonstrations: ``DEMO_SEED_OFFSET + seed`` on).
        hyperparams: Overrides of entry keys.
        hyperparams_path: Another yml.
        **train_kwargs: The other keywords of :func:`agents.learning.training.train`.

    Returns:
        ``training.train``'s ``TrainResult``.
    """
    agent = learned_agent(algo)
    if agent.method != "rlpd":
        raise ValueError(f"`algo` must be an RLPD agent, got {algo!r}.")
    check_env_id(env_id)
    seed = v.integer_at_least("seed", seed, 0)
    raw = zoo.load_hyperparams(algo, env_id, path=hyperparams_path)
    raw.update(dict(hyperparams or {}))
    s = rlpd_settings(raw)
    merged = {**dict(raw.get("env_kwargs") or {}), **dict(env_kwargs or {})}
    venv = make_teacher_venv(env_id, merged, min(s["demo_episodes"], 8), DEMO_SEED_OFFSET + seed)
    try:
        teacher = make_teacher(agent.teacher, venv, env_id=env_id, env_kwargs=merged,
                               options=s["teacher_kwargs"])
        demos = collect_demos(teacher, venv, episodes=s["demo_episodes"])
    finally:
        venv.close()
    extra = {"replay_buffer_class": DemoMixReplayBuffer,
             "replay_buffer_kwargs": {"demos": demos, "demo_fraction": s["demo_fraction"]}}
    return training.train(algo, env_id=env_id, env_kwargs=env_kwargs, out=out, seed=seed,
                          hyperparams=hyperparams, hyperparams_path=hyperparams_path,
                          model_kwargs=extra, **train_kwargs)
