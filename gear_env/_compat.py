"""What the installed Gymnasium offers, decided once for the whole package.

gear_env supports Gymnasium >= 0.29.1, the 0.29 line and the whole 1.x line. Every
difference between them that the package meets is a feature flag here, detected from
the API itself rather than from a version string, and no other module checks versions:

- ``HAS_VECTOR_API``: ``gymnasium.vector.VectorEnv`` is the 1.x class (subclasses set
  their spaces and implement ``step``/``reset``; 0.29's is the older ``step_async``/
  ``step_wait`` class whose constructor takes the spaces). Gymnasium >= 1.0.
- ``HAS_VECTOR_ENTRY_POINT``: ``gymnasium.make_vec`` builds a registered
  ``vector_entry_point`` with ``vectorization_mode="vector_entry_point"`` (0.29 has an
  experimental ``make_vec`` whose mode is ``"custom"`` and which builds 0.29's
  experimental vector API). Gymnasium >= 1.0.
- ``HAS_AUTORESET_MODE``: ``gymnasium.vector.AutoresetMode`` exists (Gymnasium >= 1.1).
  Without it, :class:`AutoresetMode` below is an enum with the same members and
  values, so the native vector env keeps its three modes on Gymnasium 1.0.
- ``NATIVE_VECTOR``: the native vector env (``HelicalGearVectorEnv``) is available and
  registered as the ``vector_entry_point`` of every gear_env id. When it is not,
  :data:`FALLBACK_NOTE` says what replaces it.
"""

from __future__ import annotations

import enum

import gymnasium
import gymnasium.envs.registration as _registration
import gymnasium.vector as _gym_vector

__all__ = [
    "FALLBACK_NOTE",
    "GYMNASIUM_VERSION",
    "HAS_AUTORESET_MODE",
    "HAS_VECTOR_API",
    "HAS_VECTOR_ENTRY_POINT",
    "NATIVE_VECTOR",
    "AutoresetMode",
    "vector_registration",
]

#: The installed Gymnasium's version string (for messages only; nothing branches on it).
GYMNASIUM_VERSION: str = gymnasium.__version__

#: 0.29's VectorEnv drives subclasses through ``step_async``/``step_wait``; 1.x's has neither.
HAS_VECTOR_API: bool = not hasattr(_gym_vector.VectorEnv, "step_wait")

#: ``VectorizeMode`` (with its ``VECTOR_ENTRY_POINT`` member) came with 1.x's ``make_vec``.
HAS_VECTOR_ENTRY_POINT: bool = hasattr(getattr(_registration, "VectorizeMode", None),
                                       "VECTOR_ENTRY_POINT")

HAS_AUTORESET_MODE: bool = hasattr(_gym_vector, "AutoresetMode")

NATIVE_VECTOR: bool = HAS_VECTOR_API and HAS_VECTOR_ENTRY_POINT

#: The documented fallback where the native vector env is unavailable (docs/ENV.md, errors).
FALLBACK_NOTE: str = (
    "On Gymnasium 0.29 the native vector env (HelicalGearVectorEnv, gym.make_vec's "
    '"vector_entry_point") needs the 1.x vector API and is not registered, so '
    'gym.make_vec(id, num_envs, vectorization_mode="sync") gives Gymnasium 0.29\'s '
    "experimental SyncVectorEnv and make_sb3_vec_env gives SB3's DummyVecEnv over single envs: the same "
    "episodes bit for bit, without the one-parallel-region step."
)

if HAS_AUTORESET_MODE:
    AutoresetMode = _gym_vector.AutoresetMode
else:

    class AutoresetMode(enum.Enum):
        """Gymnasium 1.1's ``gymnasium.vector.AutoresetMode``, for Gymnasium 1.0 and 0.29."""

        NEXT_STEP = "NextStep"
        SAME_STEP = "SameStep"
        DISABLED = "Disabled"


def vector_registration(entry_point: str) -> dict[str, str]:
    """The ``register`` keywords that name ``entry_point`` as an id's vector env.

    Empty where the native vector env is unavailable: 0.29's ``register`` accepts a
    ``vector_entry_point``, but its ``make_vec(..., "custom")`` would then build a class
    that needs the 1.x API, so the id is registered without one (``make_vec`` then
    says the id has no vector entry point).
    """
    return {"vector_entry_point": entry_point} if NATIVE_VECTOR else {}
