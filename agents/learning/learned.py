"""The learned agents by name, and what each one read while it learned (issue 27, item 1).

One place says, per learned agent, which SB3 algorithm class holds its policy, which yml
holds its hyperparameters, whom it imitated and what it read in training. The record

    {"training_reads": "observation" | [items], "teacher": None | name, "hybrid": False | base}

is *derived* by :func:`learned_record` from the run's merged configuration (the env
keywords of its yml entry with any override on top) and the method's own fixed
privileges, so it cannot drift from what the run did:

- ``env_kwargs["reward"] == "lyapunov"`` reads a twin trajectory of the true state:
  ``"twin-reward"``; ``"dispersion"`` (the env's default) and ``"return"`` are computed
  from the observation only;
- a method whose teacher reads more than the observation (``lqr``: the model and the
  true 14-state) adds ``"<teacher>-teacher"``;
- a method that never reads the env's reward (behaviour cloning, DAgger) is judged by
  its teacher and its other inputs only.

``training_reads`` is ``"observation"`` when no privileged item is left, else the sorted
list of items. At deployment every learned agent reads only the observation (the
policy's input is the env's observation array, stacked over the last ``frame_stack``
steps where the method gives it memory).

``train(algo, ...)`` writes the record into the run's ``config.yml`` (key ``learned``);
``agents.benchmark``'s report puts ``{"learned": {agent: record}}`` into results.json and
names the kind in every verdict (:func:`kind_of`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from agents.envs import ALGOS

#: Env rewards that read more than the observation, and the item each adds.
PRIVILEGED_REWARDS = {"lyapunov": "twin-reward"}
#: The env's reward when an entry names none (``HelicalGearEnv``'s default).
DEFAULT_REWARD = "dispersion"
#: The kinds a verdict names, by :func:`kind_of`.
KINDS = ("observation-trained", "privileged-trained", "hybrid", "imitation")


@dataclasses.dataclass(frozen=True)
class LearnedAgent:
    """A learned agent: its policy's SB3 algorithm, its method and fixed privileges.

    Attributes:
        name: The name (``train.py --algo``, ``agents.benchmark --agents``).
        algo: The SB3 / sb3-contrib algorithm class that holds and loads its policy
            (one of ``agents.learning.training``'s base algorithms).
        method: "rl" (trained on the env's reward), "bc", "dagger" or "rlpd".
        teacher: The controller it imitated or learned from, or None.
        teacher_reads_privileged: Whether the teacher reads more than the observation.
        hybrid: The classical controller it is built on (a residual), or False.
        uses_reward: Whether training reads the env's reward (BC and DAgger do not).
        extra_reads: Further privileged items the method always reads.
    """

    name: str
    algo: str
    method: str = "rl"
    teacher: str | None = None
    teacher_reads_privileged: bool = False
    hybrid: str | bool = False
    uses_reward: bool = True
    extra_reads: tuple[str, ...] = ()

    @property
    def yml(self) -> str:
        """The hyperparameter file, ``agents/learning/hyperparams/<name>.yml``."""
        return f"{self.name}.yml"


LEARNED: dict[str, LearnedAgent] = {
    "ppo": LearnedAgent("ppo", "ppo"),
    "sac": LearnedAgent("sac", "sac"),
    "td3": LearnedAgent("td3", "td3"),
    "a2c": LearnedAgent("a2c", "a2c"),
    "ppo_lstm": LearnedAgent("ppo_lstm", "ppo_lstm"),
    # Imitation of ogy-delay, an observation-only teacher (agents.learning.imitation).
    "bc-ogy": LearnedAgent("bc-ogy", "ppo", method="bc", teacher="ogy-delay", uses_reward=False),
    "dagger-ogy": LearnedAgent("dagger-ogy", "ppo", method="dagger", teacher="ogy-delay",
                               uses_reward=False),
    # SAC with ogy-delay's demonstrations as half of every batch (Ball et al. 2023).
    "rlpd-ogy": LearnedAgent("rlpd-ogy", "sac", method="rlpd", teacher="ogy-delay"),
    # Teacher-student distillation of lqr (model + true state) into an observation-only
    # student with a frame history.
    "dagger-lqr": LearnedAgent("dagger-lqr", "ppo", method="dagger", teacher="lqr",
                               teacher_reads_privileged=True, uses_reward=False),
    # The RL methods of agents.envs.RL_METHODS (their modules' READS say the same; the
    # test of the registry checks it): a residual on ogy-delay, a privileged critic, starts
    # near the orbit, and from-scratch settings.
    "ogy-delay+ppo": LearnedAgent("ogy-delay+ppo", "ppo", hybrid="ogy-delay"),
    "ppo-asym": LearnedAgent("ppo-asym", "ppo", extra_reads=("state-critic",)),
    "ppo-orbit": LearnedAgent("ppo-orbit", "ppo", extra_reads=("orbit-resets",)),
    "ppo-obs": LearnedAgent("ppo-obs", "ppo"),
    "sac-obs": LearnedAgent("sac-obs", "sac"),
    "td3-obs": LearnedAgent("td3-obs", "td3"),
    # sac-obs with the adaptive effort weight (agents.learning.effort.EffortAdapt): the
    # env's own reward, its weight a setting of the train env, so from scratch.
    "sac-obs-economy": LearnedAgent("sac-obs-economy", "sac"),
    # ppo-obs with an authority curriculum: the train env's band narrows from 5x the
    # task's to the task's (agents.learning.authority); the env's own settings, resets
    # and reward, so from scratch.
    "ppo-band": LearnedAgent("ppo-band", "ppo"),
    # Its privileged reference: ppo.yml (reward="lyapunov") with the same curriculum.
    "ppo-band-lyap": LearnedAgent("ppo-band-lyap", "ppo"),
}
assert set(LEARNED) <= set(ALGOS), "every learned agent is a name agents.envs.ALGOS accepts"


def learned_agent(name: str) -> LearnedAgent:
    """The registry entry of ``name``; a one-sentence ValueError for an unknown one."""
    if name not in LEARNED:
        raise ValueError(f"`algo` must be one of {', '.join(LEARNED)}, got {name!r}.")
    return LEARNED[name]


def learned_record(name: str, env_kwargs: Mapping[str, Any] | None) -> dict[str, Any]:
    """What the learned agent ``name`` read in training, from its merged env keywords.

    Args:
        name: A key of :data:`LEARNED`.
        env_kwargs: The env keywords the run trained with (the yml entry's, overrides on top).

    Returns:
        ``{"training_reads": "observation" | [items], "teacher": ..., "hybrid": ...}``.
    """
    agent = learned_agent(name)
    items = set(agent.extra_reads)
    if agent.uses_reward:
        reward = str((env_kwargs or {}).get("reward", DEFAULT_REWARD))
        if reward in PRIVILEGED_REWARDS:
            items.add(PRIVILEGED_REWARDS[reward])
    if agent.teacher is not None and agent.teacher_reads_privileged:
        items.add(f"{agent.teacher}-teacher")
    return {"training_reads": sorted(items) if items else "observation",
            "teacher": agent.teacher, "hybrid": agent.hybrid}


def kind_of(record: Mapping[str, Any]) -> str:
    """The kind a verdict names: hybrid, imitation, observation- or privileged-trained.

    A residual on a classical base is "hybrid"; an agent with a teacher is "imitation"
    (its training reads say whether the teacher was privileged); else the training reads.
    """
    if record.get("hybrid"):
        return "hybrid"
    if record.get("teacher"):
        return "imitation"
    return "observation-trained" if record.get("training_reads") == "observation" \
        else "privileged-trained"


def describe_record(record: Mapping[str, Any]) -> str:
    """One phrase for RESULTS.md, e.g. ``imitation of lqr, privileged-trained (lqr-teacher)``."""
    reads = record.get("training_reads")
    trained = ("observation-trained" if reads == "observation"
               else f"privileged-trained ({', '.join(reads)})")
    kind = kind_of(record)
    if kind == "hybrid":
        return f"hybrid on {record['hybrid']}, {trained}"
    if kind == "imitation":
        return f"imitation of {record['teacher']}, {trained}"
    return trained
