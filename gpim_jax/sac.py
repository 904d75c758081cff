"""Soft actor-critic for continuous actions, as pure functions over an explicit state.

The observation is ``Obs(state, goal)``: the env's observation plus what the policy is conditioned
on (π_μ: the one-hot skill ω; π_θ: the rendered goal g). The goal passes through one goal encoder
(``identity`` for vectors, a conv keypoint net for images). Its features are computed once per
sample and shared: the critics get them with gradients (the encoder learns from π's Q loss, as
the paper does for E), the actor and the target critics get them with ``stop_gradient``.

Update order: critic (and encoder), actor, temperature, then Polyak targets. With
``sac.parallel_update`` (the default, brax SAC's order) the actor's loss reads the critic as it was
before this update, and the temperature's step (in both orders) uses the log-probs of the actor
before its step, so the three gradient steps do not depend on each other; without it the actor
reads the updated critic.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Optional

import chex
import distrax
import flax.linen as nn
import jax
import jax.numpy as jnp
import optax
from flax import struct

from gpim_jax.config import SACConfig
from gpim_jax.networks import (
    AttentionSpec,
    CategoricalActor,
    IdentityEncoder,
    StackedTwinCritic,
    TanhGaussianActor,
    TwinCritic,
    TwinDiscreteCritic,
    stack_twin_params,
    tanh_gaussian,
    wide_first_params,
)


@struct.dataclass
class Obs:
    state: jax.Array  # [..., obs_size]
    goal: Any  # [..., *goal_shape]; in a next_obs, None means "the same goal as obs"


@struct.dataclass
class Transition:
    obs: Obs
    action: jax.Array
    reward: jax.Array
    discount: jax.Array  # 1 where the episode goes on (time limits bootstrap), 0 at a true end
    next_obs: Obs


@struct.dataclass
class SACState:
    params: Any  # {"encoder", "actor", "critic"}
    target_params: Any  # {"critic"}
    log_alpha: jax.Array
    actor_opt_state: Any
    critic_opt_state: Any
    alpha_opt_state: Any
    steps: jax.Array  # int32 count of updates


@dataclasses.dataclass(frozen=True)
class SAC:
    """The static part of SAC: networks and hyper-parameters. ``SACState`` holds the rest."""

    config: SACConfig
    action_size: int
    encoder: nn.Module = IdentityEncoder()
    state_size: Optional[int] = None  # the observation's width; needed by goal_linear / object_attention
    # ``config.object_attention``: the env's object slots (start, count, offset_dim, feature_dim)
    # and the goal-feature × object-feature mask ([G][F] of 0/1, None = all ones); see
    # networks.ObjectAttention. Hashable tuples, so that SAC stays a static argument.
    object_slots: Optional[tuple] = None
    goal_mask: Optional[tuple] = None
    # (start, stop) of the state the attention networks' MLP leaves out (sac.attention_hide_identity)
    trunk_hide: Optional[tuple] = None

    # -- networks -------------------------------------------------------------------------
    @property
    def split(self) -> Optional[int]:
        """Where the goal features start in the networks' input, with ``goal_linear`` or
        ``object_attention`` (else None)."""
        if not (self.config.goal_linear or self.config.object_attention):
            return None
        flag = "goal_linear" if self.config.goal_linear else "object_attention"
        if self.state_size is None:
            raise ValueError(f"SAC with sac.{flag} needs state_size (the observation's width)")
        return self.state_size

    @property
    def slots(self) -> Optional[tuple]:
        """The object slots of ``object_attention`` (else None)."""
        if not self.config.object_attention:
            return None
        if self.object_slots is None:
            raise ValueError("SAC with sac.object_attention needs object_slots (the env's object layout)")
        return tuple(self.object_slots)

    @property
    def net_kwargs(self) -> dict:
        slots = self.slots
        attention = None if slots is None else AttentionSpec(
            slots, mask=self.goal_mask, hide=self.trunk_hide, bias=self.config.attention_bias,
            init_scale=self.config.attention_init_scale, heads=self.config.attention_heads)
        return {"split": self.split, "attention": attention}

    @property
    def actor(self) -> TanhGaussianActor:
        toward = self.config.attention_toward if self.slots else 0.0
        if toward and self.slots[2] != self.action_size:
            raise ValueError(f"sac.attention_toward needs object offsets as wide as the actions "
                             f"({self.slots[2]} != {self.action_size})")
        return TanhGaussianActor((self.config.hidden,) * self.config.layers, self.action_size, **self.net_kwargs,
                                 toward=toward, fold_bias=self.config.fold_bias)

    @property
    def stacked_critic(self) -> bool:
        """``sac.stacked_critic`` where it applies: plain MLP heads (no goal_linear / attention)."""
        return bool(self.config.stacked_critic) and self.split is None and self.slots is None

    @property
    def wide_first(self) -> bool:
        """``sac.wide_first`` where it applies: the stacked critic without fold_bias."""
        return bool(self.config.wide_first) and self.stacked_critic and not self.config.fold_bias

    @property
    def critic(self) -> TwinCritic | StackedTwinCritic:
        if self.stacked_critic:
            return StackedTwinCritic((self.config.hidden,) * self.config.layers, fold_bias=self.config.fold_bias,
                                     wide_first=self.wide_first)
        return TwinCritic((self.config.hidden,) * self.config.layers, **self.net_kwargs)

    @property
    def optimizer(self) -> optax.GradientTransformation:
        return optax.adam(self.config.lr)

    @property
    def target_entropy(self) -> float:
        te = self.config.target_entropy
        return float(-self.action_size if te is None else te)

    def encode_goal(self, encoder_params, goal) -> jax.Array:
        return self.encoder.apply(encoder_params, goal)

    @staticmethod
    def join(state, goal_features) -> jax.Array:
        return jnp.concatenate([state, goal_features], axis=-1)

    # -- init -----------------------------------------------------------------------------
    def init(self, key: jax.Array, obs: Obs) -> SACState:
        """``obs``: one example observation with a leading batch axis."""
        k_enc, k_actor, k_critic = jax.random.split(key, 3)
        encoder_params = self.encoder.init(k_enc, obs.goal)
        features = self.join(obs.state, self.encoder.apply(encoder_params, obs.goal))
        params = {
            "encoder": encoder_params,
            "actor": self.actor.init(k_actor, features),
            "critic": self.init_critic(k_critic, features),
        }
        log_alpha = jnp.asarray(jnp.log(self.config.alpha), jnp.float32)
        return SACState(
            params=params,
            target_params={"critic": jax.tree_util.tree_map(jnp.copy, params["critic"])},
            log_alpha=log_alpha,
            actor_opt_state=self.optimizer.init(params["actor"]),
            critic_opt_state=self.optimizer.init({"encoder": params["encoder"], "critic": params["critic"]}),
            alpha_opt_state=self.optimizer.init(log_alpha),
            steps=jnp.zeros((), jnp.int32),
        )

    # -- acting ---------------------------------------------------------------------------
    def act_from_features(self, params, features, key, deterministic: bool = False) -> jax.Array:
        mean, log_std = self.actor.apply(params["actor"], features)
        if deterministic:
            return jnp.tanh(mean)
        return tanh_gaussian(mean, log_std).sample(seed=key)

    def act(self, params, obs: Obs, key, deterministic: bool = False) -> jax.Array:
        features = self.join(obs.state, self.encode_goal(params["encoder"], obs.goal))
        return self.act_from_features(params, features, key, deterministic)

    # -- the parts continuous and discrete SAC do differently ------------------------------
    def init_critic(self, key, features):
        action = jnp.zeros(features.shape[:1] + (self.action_size,), jnp.float32)
        if self.stacked_critic:  # TwinCritic's initial weights, stacked: the same initial Q heads
            twin = TwinCritic((self.config.hidden,) * self.config.layers, **self.net_kwargs)
            stacked = stack_twin_params(twin.init(key, features, action))
            return wide_first_params(stacked, self.config.layers) if self.wide_first else stacked
        return self.critic.init(key, features, action)

    def q_values(self, critic_params, features, action) -> jax.Array:
        """Q(s, a) of both heads: ``[2, B]``."""
        return self.critic.apply(critic_params, features, action)

    def soft_value(self, actor_params, critic_params, features, alpha, key) -> jax.Array:
        """V(s) = E_{a~π}[min_i Q_i(s, a) − α log π(a|s)], one sampled action: ``[B]``."""
        mean, log_std = self.actor.apply(actor_params, features)
        action, logp = tanh_gaussian(mean, log_std).sample_and_log_prob(seed=key)
        return self.critic.apply(critic_params, features, action).min(axis=0) - alpha * logp

    def actor_objective(self, actor_params, critic_params, features, alpha, key):
        """``(loss, log π per sample)`` with loss = E[α log π(a|s) − min_i Q_i(s, a)]."""
        mean, log_std = self.actor.apply(actor_params, features)
        action, logp = tanh_gaussian(mean, log_std).sample_and_log_prob(seed=key)
        q = self.critic.apply(critic_params, features, action).min(axis=0)
        return jnp.mean(alpha * logp - q), logp

    # -- learning -------------------------------------------------------------------------
    def update(self, state: SACState, batch: Transition, key: jax.Array):
        """One SAC gradient step on ``batch``; returns ``(state, metrics)``.

        When the goal encoder has its own loss (the β-VAE's Dis_loss), it is added to the
        critic loss, so that E learns from both, as in the paper's Eq. 8.
        """
        cfg = self.config
        b = batch.reward.shape[0]
        chex.assert_shape([batch.reward, batch.discount], (b,))
        chex.assert_shape(batch.action, (b, self.action_size))
        chex.assert_equal_shape([batch.obs.state, batch.next_obs.state])
        k_next, k_pi, k_enc = jax.random.split(key, 3)
        alpha = jnp.exp(state.log_alpha)
        params = state.params
        has_enc_loss = getattr(self.encoder, "has_loss", False)

        def critic_loss(enc_critic):
            goal_feat = self.encode_goal(enc_critic["encoder"], batch.obs.goal)
            if batch.next_obs.goal is None:
                next_goal_feat = goal_feat
            else:
                next_goal_feat = self.encode_goal(enc_critic["encoder"], batch.next_obs.goal)
            feat = self.join(batch.obs.state, goal_feat)
            next_feat = jax.lax.stop_gradient(self.join(batch.next_obs.state, next_goal_feat))
            next_v = self.soft_value(params["actor"], state.target_params["critic"], next_feat, alpha, k_next)
            target = batch.reward + batch.discount * cfg.discount * next_v
            if cfg.target_bound is not None:
                target = jnp.clip(target, -cfg.target_bound, cfg.target_bound)
            q = self.q_values(enc_critic["critic"], feat, batch.action)
            loss = 0.5 * jnp.mean(jnp.sum((q - jax.lax.stop_gradient(target)[None]) ** 2, axis=0))
            aux = {"q": q.mean(), "q_loss": loss}
            if has_enc_loss:  # Dis_loss of the goal encoder, on the same goals
                enc_loss, enc_m = self.encoder.apply(
                    enc_critic["encoder"], batch.obs.goal, k_enc, method="loss"
                )
                loss = loss + enc_loss
                aux.update(enc_m)
            return loss, (jax.lax.stop_gradient(feat), aux)

        enc_critic = {"encoder": params["encoder"], "critic": params["critic"]}
        (c_loss, (feat, c_aux)), c_grads = jax.value_and_grad(critic_loss, has_aux=True)(enc_critic)
        c_updates, critic_opt_state = self.optimizer.update(c_grads, state.critic_opt_state, enc_critic)
        enc_critic = optax.apply_updates(enc_critic, c_updates)

        critic_for_actor = params["critic"] if cfg.parallel_update else enc_critic["critic"]

        def actor_loss(actor_params):
            return self.actor_objective(actor_params, critic_for_actor, feat, alpha, k_pi)

        (a_loss, logp), a_grads = jax.value_and_grad(actor_loss, has_aux=True)(params["actor"])
        a_updates, actor_opt_state = self.optimizer.update(a_grads, state.actor_opt_state, params["actor"])
        actor_params = optax.apply_updates(params["actor"], a_updates)

        log_alpha, alpha_opt_state = state.log_alpha, state.alpha_opt_state
        if cfg.learn_alpha:
            entropy_gap = jax.lax.stop_gradient(logp + self.target_entropy).mean()
            al_grad = -entropy_gap  # d/d(log α) of -log α · (log π + H̄)
            al_update, alpha_opt_state = self.optimizer.update(al_grad, alpha_opt_state, log_alpha)
            log_alpha = optax.apply_updates(log_alpha, al_update)

        target_critic = optax.incremental_update(enc_critic["critic"], state.target_params["critic"], cfg.tau)
        new_state = state.replace(
            params={"encoder": enc_critic["encoder"], "actor": actor_params, "critic": enc_critic["critic"]},
            target_params={"critic": target_critic},
            log_alpha=log_alpha,
            actor_opt_state=actor_opt_state,
            critic_opt_state=critic_opt_state,
            alpha_opt_state=alpha_opt_state,
            steps=state.steps + 1,
        )
        metrics = {
            "critic_loss": c_aux.pop("q_loss"),
            "actor_loss": a_loss,
            "entropy": -logp.mean(),
            "alpha": jnp.exp(log_alpha),
            **c_aux,
        }
        return new_state, metrics


@dataclasses.dataclass(frozen=True)
class DiscreteSAC(SAC):
    """Soft actor-critic over ``action_size`` discrete actions, with the same state and update
    as :class:`SAC`. Actions travel as one-hot vectors; the policy is categorical and the
    critics give Q for every action, so the soft value and the actor loss are exact sums over
    actions instead of sampled (Christodoulou, 2019)."""

    @property
    def actor(self) -> CategoricalActor:
        return CategoricalActor((self.config.hidden,) * self.config.layers, self.action_size, **self.net_kwargs)

    @property
    def critic(self) -> TwinDiscreteCritic:
        return TwinDiscreteCritic((self.config.hidden,) * self.config.layers, self.action_size, **self.net_kwargs)

    @property
    def target_entropy(self) -> float:
        te = self.config.target_entropy
        return float(0.5 * jnp.log(self.action_size) if te is None else te)

    def init_critic(self, key, features):
        return self.critic.init(key, features)

    def q_values(self, critic_params, features, action) -> jax.Array:
        return jnp.sum(self.critic.apply(critic_params, features) * action[None], axis=-1)

    def soft_value(self, actor_params, critic_params, features, alpha, key) -> jax.Array:
        logits = self.actor.apply(actor_params, features)
        p, logp = jax.nn.softmax(logits), jax.nn.log_softmax(logits)
        q = self.critic.apply(critic_params, features).min(axis=0)
        return jnp.sum(p * (q - alpha * logp), axis=-1)

    def actor_objective(self, actor_params, critic_params, features, alpha, key):
        logits = self.actor.apply(actor_params, features)
        p, logp = jax.nn.softmax(logits), jax.nn.log_softmax(logits)
        q = jax.lax.stop_gradient(self.critic.apply(critic_params, features).min(axis=0))
        loss = jnp.mean(jnp.sum(p * (alpha * logp - q), axis=-1))
        return loss, jnp.sum(p * logp, axis=-1)  # E_π[log π] = −entropy, per sample

    def act_from_features(self, params, features, key, deterministic: bool = False) -> jax.Array:
        logits = self.actor.apply(params["actor"], features)
        if deterministic:
            index = jnp.argmax(logits, axis=-1)
        else:
            index = distrax.Categorical(logits=logits).sample(seed=key)
        return jax.nn.one_hot(index, self.action_size)
