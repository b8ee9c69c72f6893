"""Learning from a teacher: where a classical controller meets a learner (issue 27).

This layer sits above :mod:`agents.controllers` and :mod:`agents.learning` (which do not
import each other) and below :mod:`agents.evaluate`:

- :mod:`agents.teaching.demos`: a controller as an SB3 policy over a vector env
  (``TeacherPolicy``, DAgger's expert), its demonstrations (``collect_demos``);
- :mod:`agents.teaching.imitation`: ``bc-ogy``, ``dagger-ogy``, ``dagger-lqr`` with the
  ``imitation`` library (BC, DAgger);
- :mod:`agents.teaching.rlpd`: ``rlpd-ogy``, SAC with half of every batch demonstrations.

:func:`train_agent` trains any learned agent by name (``agents.learning.learned.LEARNED``):
the methods here, every other one with ``agents.learning.training.train``. ``train.py``
and ``agents.benchmark`` call it.
"""

from __future__ import annotations

from agents.learning import training
from agents.learning.learned import learned_agent


def train_agent(algo: str, **kwargs) -> training.TrainResult:
    """Train the learned agent ``algo`` with the keywords of ``training.train``.

    BC / DAgger agents (:func:`agents.teaching.imitation.train_imitation`) take no SB3
    callbacks or checkpoints (those keywords are accepted and ignored, and the learning
    curve is the final point); ``resume`` continues a killed run from its last DAgger
    round or BC's saved demonstrations.
    """
    method = learned_agent(algo).method
    if method in ("bc", "dagger"):
        # optional (the `train` extra): SB3 and torch load only when an agent is trained
        from agents.teaching.imitation import train_imitation

        kept = ("env_id", "env_kwargs", "out", "timesteps", "n_envs", "seed", "hyperparams",
                "hyperparams_path", "resume", "progress_bar", "torch_threads", "verbose")
        return train_imitation(algo, **{k: x for k, x in kwargs.items() if k in kept})
    if method == "rlpd":
        # optional (the `train` extra): SB3 and torch load only when an agent is trained
        from agents.teaching.rlpd import train_rlpd

        return train_rlpd(algo, **kwargs)
    return training.train(algo, **kwargs)


def main(argv: list[str] | None = None) -> int:
    """``train.py``: ``agents.learning.training.main`` training through :func:`train_agent`."""
    return training.main(argv, train_fn=train_agent)
