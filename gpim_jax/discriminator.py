"""The skill discriminator q_φ(ω|view), shared reward network of both policies.

Loss: −log q_φ(ω|s_{t+1}) on π_μ's transitions only. Reward: log q_φ(ω|s_{t+1}) − log p(ω) with
p(ω) uniform over K skills, so −log p(ω) = log K. The view is rescaled from the env's box to
[-1, 1] before the network.

With ``density_lambda`` λ < 1 the discriminator also fits a density model q_ν of the same
(rescaled) views, and π_μ's reward becomes λ·[log q_φ(ω|s') − log p(ω)] + (λ − 1)·log q_ν(s')
(the paper's state-marginal variant); its parameters then sit beside q_φ's, ``{"q": ..., "nu": ...}``.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Optional, Sequence

import jax
import jax.numpy as jnp
import optax
from flax import struct

from gpim_jax.config import DiscConfig
from gpim_jax.networks import Discriminator as DiscriminatorNet
from gpim_jax.networks import GaussianMixtureDensity


@struct.dataclass
class DiscState:
    params: Any
    opt_state: Any


@dataclasses.dataclass(frozen=True)
class Discriminator:
    config: DiscConfig
    num_skills: int
    view_low: Sequence[float]  # bounds of the features q_φ sees, rescaled to [-1, 1]
    view_high: Sequence[float]
    features: Optional[Callable] = None  # view -> what q_φ sees (the env's disc_features)
    informative: Optional[Callable] = None  # view -> bool: whether it carries a skill (goal_valid)

    @property
    def net(self) -> DiscriminatorNet:
        return DiscriminatorNet((self.config.hidden,) * self.config.layers, self.num_skills,
                                fold_bias=self.config.fold_bias)

    @property
    def optimizer(self):
        return optax.adam(self.config.lr)

    def _normalise(self, view):
        if self.features is not None:
            view = self.features(view)
        low = jnp.asarray(self.view_low, jnp.float32)
        high = jnp.asarray(self.view_high, jnp.float32)
        return 2.0 * (view - low) / (high - low) - 1.0

    @property
    def ensemble(self) -> int:
        return self.config.ensemble

    @property
    def with_density(self) -> bool:
        return self.config.density_lambda < 1.0

    @property
    def density_net(self) -> GaussianMixtureDensity:
        return GaussianMixtureDensity(self.config.density_components, self.config.density_min_std)

    def init(self, key) -> DiscState:
        x = jnp.zeros((1, len(self.view_low)), jnp.float32)
        k_nu = jax.random.fold_in(key, 1)  # q_φ keeps ``key``: its init is the same with or without q_ν
        if self.ensemble == 1:
            params = self.net.init(key, x)
        else:  # member parameters stacked on a leading axis
            params = jax.vmap(lambda k: self.net.init(k, x))(jax.random.split(key, self.ensemble))
        if self.with_density:
            params = {"q": params, "nu": self.density_net.init(k_nu, x)}
        return DiscState(params=params, opt_state=self.optimizer.init(params))

    def _q(self, params):
        return params["q"] if self.with_density else params

    def log_density(self, params, view) -> jax.Array:
        """log q_ν(view) ``[...]`` of the density model (in q_φ's rescaled input units)."""
        return self.density_net.apply(params["nu"], self._normalise(view))

    def member_log_probs(self, params, view) -> jax.Array:
        """log q_e(·|view) of each member: ``[E, ..., K]`` (E = 1 without an ensemble)."""
        params = self._q(params)
        x = self._normalise(view)
        if self.ensemble == 1:
            return jax.nn.log_softmax(self.net.apply(params, x), axis=-1)[None]
        return jax.nn.log_softmax(jax.vmap(lambda p: self.net.apply(p, x))(params), axis=-1)

    def _mixture(self, member) -> jax.Array:
        """The members' ``[E, ..., K]`` log probabilities -> log of their mean, ``[..., K]``."""
        if self.ensemble == 1:
            return member[0]
        return jax.nn.logsumexp(member, axis=0) - jnp.log(float(self.ensemble))

    def log_probs(self, params, view) -> jax.Array:
        """log q_φ(·|view): ``[..., K]``; with an ensemble, the log of the members' mean."""
        return self._mixture(self.member_log_probs(params, view))

    def disagreement(self, params, view) -> jax.Array:
        """H(mean_e q_e) − mean_e H(q_e) ``[...]``, ≥ 0; 0 without an ensemble."""
        member = self.member_log_probs(params, view)
        mean = self._mixture(member)
        entropy = lambda logp: -jnp.sum(jnp.exp(logp) * logp, axis=-1)  # noqa: E731
        return entropy(mean) - entropy(member).mean(axis=0)

    def mask(self, view, goalless_on=None) -> Optional[jax.Array]:
        """Which views q_φ scores (``[...]`` bool), or None for all: with ``goalless_log_q`` set,
        the views the env says render a goal. ``goalless_on`` (bool, a scalar or per sample, broadcast
        against the views; the train step's ``GPIM.goalless_on``): where False, views are scored."""
        if self.informative is None or self.config.goalless_log_q is None:
            return None
        m = self.informative(view)
        return m if goalless_on is None else m | jnp.logical_not(goalless_on)

    def reward(self, params, view, skill, explore: bool = False, goalless_on=None) -> jax.Array:
        """log q_φ(ω|view) − log p(ω), p uniform (log q floored at ``config.log_q_floor`` if set;
        ``goalless_log_q`` in place of log q on masked views, see ``DiscConfig.goalless_log_q``).
        ``explore`` (π_μ's reward): plus ``disagreement_bonus`` × the ensemble's disagreement, and
        with ``density_lambda`` λ < 1, λ·(that) + (λ − 1)·log q_ν(view)."""
        logq = jnp.take_along_axis(self._floored(self.log_probs(params, view)), skill[..., None], axis=-1)[..., 0]
        r = self._goalless(logq, view, goalless_on) + jnp.log(float(self.num_skills))
        if explore and self.config.disagreement_bonus > 0:
            r = r + self.config.disagreement_bonus * self.disagreement(params, view)
        if explore and self.with_density:
            lam = self.config.density_lambda
            r = lam * r + (lam - 1.0) * self.log_density(params, view)
        return r

    def _floored(self, logq):
        return logq if self.config.log_q_floor is None else jnp.maximum(logq, self.config.log_q_floor)

    def _goalless(self, logq, view, goalless_on):
        m = self.mask(view, goalless_on)
        return logq if m is None else jnp.where(m, logq, self.config.goalless_log_q)

    def posterior_reward(self, params, view, goal_view, goalless_on=None) -> jax.Array:
        """Σ_ω q_φ(ω|goal_view)·[log q_φ(ω|view) − log p(ω)] ``[...]``: π_θ's reward averaged over
        the skills q_φ gives the goal's own view, instead of read at the one skill ω that rendered
        it (``theta_reward="posterior"``). Where q_φ(·|goal view) is p(ω|g) this is the same
        objective E[log q_φ(ω|s̃')] with ω integrated out; and since a cross-entropy is never
        below the entropy (Gibbs), it is highest where q_φ(·|view) = q_φ(·|goal view), i.e. at
        views q_φ cannot tell from the goal's, however the skills share them. The weights carry no
        gradient; log q floored and views at no goal scored as in :meth:`reward`."""
        w = jax.lax.stop_gradient(jnp.exp(self.log_probs(params, goal_view)))
        logq = jnp.sum(w * self._floored(self.log_probs(params, view)), axis=-1)
        return self._goalless(logq, view, goalless_on) + jnp.log(float(self.num_skills))

    def loss(self, params, view, skill, goalless_on=None):
        """−log q_φ(ω|view) and accuracy, averaged over the scored views (all, or the masked-in
        ones; 0 where a batch has none)."""
        # each member learns on its own: the loss is the mean of the members' own −log q_e
        member = self.member_log_probs(params, view)
        # log q_e(ω|view) read through a one-hot mask, not take_along_axis: the same values, but
        # its gradient is an elementwise select that fuses with log_softmax's, where a gather's is
        # a scatter (two more kernels per update on a GPU: benchmarks/s44/call6/hlo)
        hot = skill[None, ..., None] == jnp.arange(self.num_skills)
        logq = jnp.sum(jnp.where(hot, member, 0.0), axis=-1).mean(axis=0)
        hit = (jnp.argmax(self._mixture(member), axis=-1) == skill).astype(jnp.float32)
        m = self.mask(view, goalless_on)
        if m is None:
            return -jnp.mean(logq), jnp.mean(hit)
        w = m.astype(jnp.float32)
        n = jnp.maximum(w.sum(), 1.0)
        return -(w * logq).sum() / n, (w * hit).sum() / n

    def _objective(self, params, view, skill, goalless_on=None):
        loss, acc = self.loss(params, view, skill, goalless_on)
        aux = {"disc_loss": loss, "disc_accuracy": acc}
        if self.with_density:  # q_ν: maximum likelihood on the same views (all of them)
            nll = -jnp.mean(self.log_density(params, view))
            aux["density_nll"] = nll
            loss = loss + nll
        return loss, aux

    def update(self, state: DiscState, view, skill, goalless_on=None):
        (_, metrics), grads = jax.value_and_grad(self._objective, has_aux=True)(state.params, view, skill,
                                                                                 goalless_on)
        updates, opt_state = self.optimizer.update(grads, state.opt_state, state.params)
        params = optax.apply_updates(state.params, updates)
        return DiscState(params=params, opt_state=opt_state), metrics
