"""flax.linen networks: MLP, tanh-Gaussian actor, twin critic, discriminator and goal encoders."""

from __future__ import annotations

from typing import Optional, Sequence

import distrax
import flax.linen as nn
import jax
import jax.numpy as jnp

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


class MLP(nn.Module):
    hidden: Sequence[int]
    out: Optional[int] = None

    @nn.compact
    def __call__(self, x):
        for h in self.hidden:
            x = nn.relu(nn.Dense(h)(x))
        if self.out is not None:
            x = nn.Dense(self.out)(x)
        return x


class TanhGaussianActor(nn.Module):
    """π(a|features): a diagonal Gaussian squashed by tanh into [-1, 1]^A."""

    hidden: Sequence[int]
    action_size: int

    @nn.compact
    def __call__(self, features):
        h = MLP(self.hidden)(features)
        mean = nn.Dense(self.action_size)(h)
        log_std = jnp.clip(nn.Dense(self.action_size)(h), LOG_STD_MIN, LOG_STD_MAX)
        return mean, log_std


def tanh_gaussian(mean, log_std) -> distrax.Distribution:
    base = distrax.MultivariateNormalDiag(mean, jnp.exp(log_std))
    return distrax.Transformed(base, distrax.Block(distrax.Tanh(), ndims=1))


class TwinCritic(nn.Module):
    """Two independent Q(features, action) heads; returns ``[2, batch]``."""

    hidden: Sequence[int]

    @nn.compact
    def __call__(self, features, action):
        x = jnp.concatenate([features, action], axis=-1)
        q1 = MLP(self.hidden, out=1)(x)[..., 0]
        q2 = MLP(self.hidden, out=1)(x)[..., 0]
        return jnp.stack([q1, q2], axis=0)


# -- goal encoders: goal -> features ----------------------------------------------------------


class IdentityEncoder(nn.Module):
    """Flattens a vector goal and, when its bounds are known, rescales it to [-1, 1]."""

    low: Optional[Sequence[float]] = None
    high: Optional[Sequence[float]] = None

    @nn.compact
    def __call__(self, goal):
        goal = goal.astype(jnp.float32)
        if self.low is not None and self.high is not None:
            low = jnp.asarray(self.low, jnp.float32)
            high = jnp.asarray(self.high, jnp.float32)
            goal = 2.0 * (goal - low) / (high - low) - 1.0
        return goal.reshape(goal.shape[: goal.ndim - 1] + (-1,))


class MLPEncoder(nn.Module):
    hidden: Sequence[int]
    features: int

    @nn.compact
    def __call__(self, goal):
        x = goal.astype(jnp.float32).reshape(goal.shape[:1] + (-1,)) if goal.ndim > 1 else goal
        return MLP(self.hidden, out=self.features)(x)


def spatial_soft_argmax(feature_map: jax.Array, temperature: jax.Array) -> jax.Array:
    """Expected (x, y) in [-1, 1] of each channel's softmax over positions: ``[B, H, W, C] -> [B, 2C]``."""
    b, h, w, c = feature_map.shape
    logits = feature_map.reshape(b, h * w, c) / temperature
    p = jax.nn.softmax(logits, axis=1)  # over positions
    xs = jnp.linspace(-1.0, 1.0, w)
    ys = jnp.linspace(1.0, -1.0, h)  # image row 0 is the top: y up
    grid_x = jnp.tile(xs[None, :], (h, 1)).reshape(h * w)
    grid_y = jnp.tile(ys[:, None], (1, w)).reshape(h * w)
    ex = jnp.einsum("bpc,p->bc", p, grid_x)
    ey = jnp.einsum("bpc,p->bc", p, grid_y)
    return jnp.concatenate([ex, ey], axis=-1)


class SpatialSoftmaxEncoder(nn.Module):
    """Image goal encoder: a patch conv (kernel = stride = ``patch``) -> per-channel spatial
    soft-argmax, i.e. the image coordinates where each learned channel fires.

    The patch conv is written as reshape + Dense: the same function as ``nn.Conv`` with
    ``kernel_size = strides = patch``, several times faster on XLA:CPU.
    """

    channels: int = 16
    patch: int = 5

    @nn.compact
    def __call__(self, image):
        b, h, w, c = image.shape
        p = self.patch
        if h % p or w % p:
            raise ValueError(f"image {h}x{w} is not divisible into {p}x{p} patches")
        x = image.astype(jnp.float32) * 2.0 - 1.0
        x = x.reshape(b, h // p, p, w // p, p, c).transpose(0, 1, 3, 2, 4, 5)
        x = nn.Dense(self.channels)(x.reshape(b, h // p, w // p, p * p * c))
        log_temp = self.param("log_temperature", nn.initializers.constant(jnp.log(0.1)), ())
        return spatial_soft_argmax(x, jnp.exp(log_temp))


class Discriminator(nn.Module):
    """q_φ(ω|view): logits over K skills."""

    hidden: Sequence[int]
    num_skills: int

    @nn.compact
    def __call__(self, view):
        return MLP(self.hidden, out=self.num_skills)(view)
