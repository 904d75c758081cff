"""Environments of gpim_jax: each a brax ``Env`` with the goal contract of :mod:`envs.base`."""

from __future__ import annotations

from envs.base import GoalEnv, GoalSpec
from envs.nav2d import Nav2D

_REGISTRY = {
    "nav2d": Nav2D,
}

ENV_NAMES = tuple(sorted(_REGISTRY))


def make_env(name: str, **kwargs) -> GoalEnv:
    """Build the environment called ``name``; a clear one-line error for an unknown name."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown env {name!r}; known envs: {', '.join(ENV_NAMES)}")
    return _REGISTRY[name](**kwargs)


__all__ = ["ENV_NAMES", "GoalEnv", "GoalSpec", "make_env", "Nav2D"]
