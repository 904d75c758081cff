"""Environments of gpim_jax: each a brax ``Env`` with the goal contract of :mod:`envs.base`."""

from __future__ import annotations

import importlib

from envs.base import GoalEnv, GoalSpec
from envs.nav2d import Nav2D

# name -> "module:Class"; modules are imported on first use
_REGISTRY = {
    "nav2d": "envs.nav2d:Nav2D",
    "colour_shape": "envs.colour_shape:ColourShapeNav",
    "push": "envs.push:ObjectPush",
    "grid7": "envs.gridworld:GridNav",
    "fourrooms": "envs.gridworld:FourRooms",
    "archery": "envs.archery:Archery",
    "archery_stochastic": "envs.archery:ArcheryStochastic",
    "halfcheetah": "envs.mujoco:HalfCheetah",
    "swimmer": "envs.mujoco:Swimmer",
    "fetch": "envs.fetch:Fetch",
}

ENV_NAMES = tuple(sorted(_REGISTRY))


def env_class(name: str) -> type:
    """The class of the environment called ``name``; a clear one-line error for an unknown name."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown env {name!r}; known envs: {', '.join(ENV_NAMES)}")
    module, cls = _REGISTRY[name].split(":")
    return getattr(importlib.import_module(module), cls)


def make_env(name: str, **kwargs) -> GoalEnv:
    """Build the environment called ``name`` (``kwargs``: its constructor's arguments)."""
    cls = env_class(name)
    try:
        return cls(**kwargs)
    except TypeError as e:
        raise ValueError(f"env {name!r} does not take the arguments {sorted(kwargs)}: {e}") from None


def env_from_config(config) -> GoalEnv:
    """The env a :class:`gpim_jax.config.GPIMConfig` names, with its ``env_kwargs``."""
    import json

    return make_env(config.env, **(json.loads(config.env_kwargs) if config.env_kwargs else {}))


__all__ = ["ENV_NAMES", "GoalEnv", "GoalSpec", "env_class", "env_from_config", "make_env", "Nav2D"]
