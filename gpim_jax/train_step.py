"""GPIM's Algorithm 1 as one pure, jitted training step.

One ``train_step(state) -> (state, metrics)``:

1. sample a skill ω ~ p(ω) (uniform over K) for each of the B environments;
2. Step I: from s_0 ~ p_0, roll π_μ(a|s, ω) for T steps (steps 2–4: :meth:`GPIM.collect`);
3. render the goals from the states π_μ reached: g = Render(s_T) (``final``) or
   g_t = Render(s_{t+1}) (``trajectory``);
4. Step II: from a fresh s̃_0 ~ p_0, roll π_θ(a|s̃, g) for T steps;
5. insert both rollouts into their replay buffers (goal *views* are stored, images are rendered
   again when a batch is sampled);
6. ``updates_per_step`` times: a SAC update of π_μ on r = log q_φ(ω|s_{t+1}) − log p(ω), an SGD
   step of q_φ maximising log q_φ(ω|s_{t+1}) on π_μ's data, and a SAC update of π_θ on
   r̃ = log q_φ(ω|s̃_{t+1}) − log p(ω) (:meth:`GPIM.learn`). Rewards use the current q_φ. With
   ``config.theta_mu_share`` some rows of π_θ's batch are π_μ's transitions relabelled with the
   goal of their own episode (:meth:`GPIM.mu_as_theta`).

Two exact shortcuts, on where they apply: with trajectory goals, steps 2–4 run as one lockstep
scan (π_θ one env step behind π_μ, ``rollout_lockstep``); with vector goals, step 6's two SAC
updates run as one vmapped update (``pair_update``). See ``GPIMConfig.lockstep_rollouts`` and
``fuse_updates``.

``make_train_step(config, env)`` returns that function; ``make_train_call`` scans it between the
host's logging / evaluation / checkpoint points. With ``config.data_parallel`` on, the same step
runs SPMD over a device mesh (``gpim_jax.parallel``): envs and buffers sharded, parameters
replicated.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import chex
import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from envs.base import GoalEnv
from gpim_jax import parallel
from gpim_jax.buffer import ReplayBuffer, buffer_add, buffer_indices, buffer_init, buffer_take
from gpim_jax.config import ConfigError, GPIMConfig
from gpim_jax.discriminator import Discriminator, DiscState
from gpim_jax.networks import IdentityEncoder, MLPEncoder, PadEncoder, SpatialSoftmaxEncoder, VAEGoalEncoder
from gpim_jax.rollout import Trajectory, flatten_time, reset_batch, rollout
from gpim_jax.sac import SAC, DiscreteSAC, Obs, SACState, Transition


@struct.dataclass
class GPIMState:
    mu: SACState  # π_μ(a|s, ω)
    theta: SACState  # π_θ(a|s̃, g)
    disc: DiscState  # q_φ(ω|s)
    mu_buffer: ReplayBuffer
    theta_buffer: ReplayBuffer
    key: jax.Array
    train_steps: jax.Array  # int32
    env_steps: jax.Array  # int32, both policies' steps
    # ``config.overlap_rollouts`` only (None otherwise): the goal views π_μ rendered in the
    # previous train step (held-out ones already swapped) and their skills, which π_θ follows now
    pending_goal_views: Any = None
    pending_skill: Any = None


def make_goal_encoder(config: GPIMConfig, env: GoalEnv, render_mode: str):
    spec = env.goal_spec(render_mode)
    kind = config.encoder.kind
    if kind == "auto":
        kind = "spatial_softmax" if spec.kind == "image" else "identity"
    table = None
    if config.encoder.goal_table:
        if kind != "vae":
            raise ConfigError(f"encoder.goal_table needs encoder.kind vae, got {kind!r}")
        if jax.eval_shape(env.goal_table_views) is None:  # shapes only: nothing runs before a compile
            raise ConfigError(f"encoder.goal_table needs an env whose goals are a finite set; {env.name!r} has no goal_table_views")

        def table():  # the G goals, rendered inside the traced update (G renders, not B)
            return jax.vmap(lambda v: env.render_goal(v, render_mode))(env.goal_table_views())
    if kind == "identity":
        if spec.kind == "image":
            return IdentityEncoder()
        return IdentityEncoder(low=spec.low, high=spec.high)
    if kind == "mlp":
        return MLPEncoder((config.sac.hidden,), config.encoder.features)
    if kind == "spatial_softmax":
        if spec.kind != "image":
            raise ConfigError(f"encoder spatial_softmax needs image goals, got {render_mode!r} goals")
        e = config.encoder
        return SpatialSoftmaxEncoder(channels=e.channels, patch=e.patch)
    if kind == "vae":
        e = config.encoder
        if e.foreground and spec.kind != "image":
            raise ConfigError(f"encoder.foreground needs image goals, got {render_mode!r} goals")
        if e.factorised and spec.kind != "image":
            raise ConfigError(f"encoder.factorised needs image goals, got {render_mode!r} goals")
        if e.vae_batch is not None and e.vae_batch > config.sac.batch_size:
            raise ConfigError(f"encoder.vae_batch {e.vae_batch} exceeds sac.batch_size {config.sac.batch_size}")
        if spec.kind == "image" and (spec.shape[0] % e.patch or spec.shape[1] % e.patch):
            raise ConfigError(f"encoder.patch {e.patch} does not divide the {spec.shape[:2]} goal image")
        return VAEGoalEncoder(
            goal_shape=tuple(spec.shape), z_dim=e.z_dim, hidden=config.sac.hidden,
            alpha=e.vae_alpha, beta=e.vae_beta, policy_grad=e.vae_policy_grad,
            channels=e.channels, patch=e.patch, loss_batch=e.vae_batch,
            foreground=e.foreground, factorised=e.factorised, table=table,
            low=None if spec.kind == "image" else spec.low, high=None if spec.kind == "image" else spec.high,
        )
    raise ConfigError(f"unknown encoder kind {kind!r}")


@dataclasses.dataclass(frozen=True)
class GPIM:
    """The static parts of a GPIM run: config, env and the three learners."""

    config: GPIMConfig
    env: GoalEnv

    def _factor_mask(self, mode: str, fd: int) -> tuple:
        """π_θ's attention mask for a factorised VAE encoder: the env's ``goal_factor_mask`` (one
        row per factor, colour then shape), each row repeated for its half of z."""
        rows = self.env.goal_factor_mask(mode)
        if rows is None or len(rows) != 2 or sorted({len(r) for r in rows}) != [fd]:
            raise ConfigError(f"encoder.factorised with sac.theta_object_attention needs the env's goal_factor_mask"
                              f"({mode!r}) as [2, {fd}] (colour, shape rows); {self.env.name!r} gives "
                              f"{None if rows is None else [len(r) for r in rows]}")
        half = self.config.encoder.z_dim // 2
        return tuple(tuple(rows[f]) for f in (0, 1) for _ in range(half))

    def __post_init__(self):
        mode = self.config.goal_render
        if mode == "auto":
            mode = self.env.default_render
        self.env.check_render_mode(mode)
        object.__setattr__(self, "render_mode", mode)
        object.__setattr__(self, "goal_spec", self.env.goal_spec(mode))
        cfg = self.config
        mesh, shards = parallel.resolve(cfg)  # one-line ConfigError if the shards do not fit
        object.__setattr__(self, "mesh", mesh)  # None: one device
        object.__setattr__(self, "num_shards", shards)  # S env groups / buffer blocks
        if cfg.holdout_goals:
            self.env.check_goal_set(cfg.holdout_goals)
        if cfg.mu_speed_min < 1.0 and self.env.discrete_actions:
            raise ConfigError(f"mu_speed_min scales continuous actions; {self.env.name!r} has discrete ones")
        sac_cls = DiscreteSAC if self.env.discrete_actions else SAC
        obs_size = int(self.env.observation_size)
        mu_encoder, encoder = IdentityEncoder(), make_goal_encoder(cfg, self.env, mode)
        attention = cfg.sac.object_attention or cfg.sac.theta_object_attention
        fusable = not self.env.discrete_actions and isinstance(encoder, IdentityEncoder) and not attention
        if cfg.fuse_updates == "on" and not fusable:
            raise ConfigError("fuse_updates on needs continuous actions, vector goals read as they are "
                              f"(encoder identity) and no sac.object_attention; got {type(encoder).__name__}"
                              f" on {self.env.name!r}")
        slots, theta_mask = None, None
        if attention:
            slots = self.env.object_slots
            if slots is None:
                raise ConfigError(f"sac.object_attention needs an env with object_slots; {self.env.name!r} has none")
            slots = tuple(int(x) for x in slots)
            start, count, od, fd = slots
            if start < 0 or count < 1 or start + count * (od + fd) > obs_size:
                raise ConfigError(f"env {self.env.name!r}: object_slots {slots} do not fit its {obs_size}-wide observation")
            if cfg.sac.attention_toward and (self.env.discrete_actions or od != self.env.action_size):
                raise ConfigError(f"sac.attention_toward needs continuous actions as wide as the object offsets "
                                  f"({od}); {self.env.name!r} has {self.env.action_size}"
                                  f"{' discrete' if self.env.discrete_actions else ''}")
            width = int(np.prod(self.goal_spec.shape))
            if isinstance(encoder, IdentityEncoder):  # π_θ reads the goal as it is: the env's mask applies
                theta_mask = self.env.goal_object_mask(mode)
            elif getattr(encoder, "factorised", False):  # z = (colour half, shape half): each its factor's row
                theta_mask, width = self._factor_mask(mode, fd), cfg.encoder.z_dim
            if theta_mask is not None:
                theta_mask = tuple(tuple(float(v) for v in row) for row in theta_mask)
                cols = sorted({len(r) for r in theta_mask})
                if len(theta_mask) != width or cols != [fd]:
                    raise ConfigError(f"env {self.env.name!r}: goal_object_mask({mode!r}) must be [{width}, {fd}] "
                                      f"(goal width, object feature width), got [{len(theta_mask)}, "
                                      f"{'/'.join(map(str, cols))}]")
        hide = None
        if cfg.sac.attention_hide_identity:
            hide = self.env.identity_slots
            if hide is None or not 0 <= int(hide[0]) <= int(hide[1]) <= slots[0]:
                raise ConfigError(f"sac.attention_hide_identity needs the env's identity_slots (start, stop) before its "
                                  f"object block (start {slots[0]}); {self.env.name!r} gives {hide}")
            hide = (int(hide[0]), int(hide[1]))
        fuse = fusable and cfg.fuse_updates != "off"
        if fuse:  # one network shape for both: goal features zero-padded to one width
            width = max(cfg.num_skills, int(np.prod(self.goal_spec.shape)))
            mu_encoder, encoder = PadEncoder(mu_encoder, width), PadEncoder(encoder, width)
            object.__setattr__(self, "pair_sac", SAC(cfg.sac, self.env.action_size, IdentityEncoder(), obs_size))
        object.__setattr__(self, "fuse", fuse)
        # π_μ's goal features are the one-hot skill (width K): no mask, each skill its own preferences
        mu_cfg, theta_cfg = cfg.sac, cfg.sac
        if cfg.sac.theta_object_attention:  # π_θ alone attends; π_μ keeps its networks
            mu_cfg = dataclasses.replace(cfg.sac, theta_object_attention=False, attention_toward=0.0,
                                         attention_hide_identity=False, attention_bias=True,
                                         attention_init_scale=1.0, attention_heads=1)
            theta_cfg = dataclasses.replace(cfg.sac, theta_object_attention=False, goal_linear=False,
                                            object_attention=True)
        object.__setattr__(self, "mu_sac", sac_cls(mu_cfg, self.env.action_size, mu_encoder, obs_size,
                                                     object_slots=slots if mu_cfg.object_attention else None,
                                                     trunk_hide=hide if mu_cfg.object_attention else None))
        object.__setattr__(self, "theta_sac",
                           sac_cls(theta_cfg, self.env.action_size, encoder, obs_size,
                                   object_slots=slots, goal_mask=theta_mask, trunk_hide=hide))
        lockstep = cfg.lockstep_rollouts == "on" or (
            cfg.lockstep_rollouts == "auto" and cfg.goal_mode == "trajectory" and not cfg.overlap_rollouts
            and self.env.goal_free_reset
        )
        if lockstep and not self.env.goal_free_reset:
            raise ConfigError(f"lockstep_rollouts on: env {self.env.name!r} draws s̃_0 given the goal (reset_for_goal)")
        object.__setattr__(self, "lockstep", lockstep)
        low, high = self.env.disc_feature_bounds
        features, informative = self.env.disc_features, self.env.goal_valid
        if cfg.disc.time_input:  # q_φ's view gets the step index t+1 of s_{t+1} as a last entry
            low, high = tuple(low) + (1.0,), tuple(high) + (float(self.T),)
            env_features, env_valid = features, informative
            features = lambda v: jnp.concatenate([env_features(v[..., :-1]), v[..., -1:]], axis=-1)  # noqa: E731
            informative = lambda v: env_valid(v[..., :-1])  # noqa: E731
        object.__setattr__(self, "disc", Discriminator(cfg.disc, cfg.num_skills, low, high, features, informative))

    # -- shapes ---------------------------------------------------------------------------
    @property
    def T(self) -> int:
        return self.env.episode_length

    @property
    def trajectory_goals(self) -> bool:
        return self.config.goal_mode == "trajectory"

    def render(self, views: jax.Array) -> jax.Array:
        """Render goal views ``[..., d]`` into goals ``[..., *goal_shape]``."""
        flat = views.reshape((-1, views.shape[-1]))
        goals = jax.vmap(lambda v: self.env.render_goal(v, self.render_mode))(flat)
        return goals.reshape(views.shape[:-1] + goals.shape[1:])

    def theta_goals(self, views: jax.Array) -> jax.Array:
        """π_θ's goals in its replay batches: rendered from ``views``, or with
        ``encoder.goal_table`` their indices into the env's goal table (E renders the table)."""
        if self.config.encoder.goal_table:
            return self.env.goal_index(views)
        return self.render(views)

    def disc_view(self, view, t=None):
        """What q_φ scores: the view of s_{t+1}, and with ``disc.time_input`` also its step index
        ``t`` (1..T; ``None``: the views are time-major ``[T, ...]`` and t is their position + 1)."""
        if not self.config.disc.time_input:
            return view
        if t is None:
            t = jnp.arange(1, view.shape[0] + 1).reshape((-1,) + (1,) * (view.ndim - 2))
            t = jnp.broadcast_to(t, view.shape[:-1])
        return jnp.concatenate([view, t[..., None].astype(view.dtype)], axis=-1)

    def goal_disc_view(self, goal_views, t=None):
        """What q_φ scores of the states goals were rendered from: g_t = Render(s_{t+1}) carries
        π_θ's step index ``t`` (trajectory goals); g = Render(s_T) carries T (final goals)."""
        if self.config.disc.time_input and not self.trajectory_goals:
            t = jnp.full(goal_views.shape[:-1], self.T, jnp.int32)
        return self.disc_view(goal_views, t)

    def skill_obs(self, obs, skill) -> Obs:
        return Obs(state=obs, goal=jax.nn.one_hot(skill, self.config.num_skills))

    def _step_item(self):
        """What every replay item holds (both policies): one transition and its skill."""
        o, a, d = self.env.observation_size, self.env.action_size, self.env.view_size
        f = jnp.zeros
        item = {"obs": f((o,)), "skill": jnp.zeros((), jnp.int32), "action": f((a,)),
                "next_obs": f((o,)), "next_view": f((d,)), "done": f(())}
        if self.config.disc.time_input:
            item["t"] = jnp.zeros((), jnp.int32)  # step index of next_obs, 1..T
        return item

    def _mu_item(self):
        item = self._step_item()
        if self.config.theta_mu_share:
            if self.trajectory_goals:  # the view of s_{t+2}: the next goal g_{t+1} of π_μ's own episode
                item["next_goal_view"] = jnp.zeros((self.env.view_size,))
            else:  # the view of that π_μ episode's s_T: its goal for π_θ
                item["final_view"] = jnp.zeros((self.env.view_size,))
        return item

    def _theta_item(self):
        item = self._step_item()
        item["goal_view"] = jnp.zeros((self.env.view_size,))
        if self.trajectory_goals:
            item["next_goal_view"] = jnp.zeros((self.env.view_size,))
        if self.config.theta_reward == "l2_state":  # the observation g_t was rendered from
            item["goal_obs"] = jnp.zeros((self.env.observation_size,))
        if self.config.theta_hindsight:  # the view of s̃_{t+2} (g_{t+1} of π_θ's own rollout), or
            # with theta_hindsight_horizon that of a later s̃_{t+1+j} of the same episode
            item["own_next_goal_view"] = jnp.zeros((self.env.view_size,))
        return item

    # -- init -----------------------------------------------------------------------------
    def init(self, key: jax.Array) -> GPIMState:
        k_mu, k_theta, k_disc, key = jax.random.split(key, 4)
        k_pending = jax.random.fold_in(k_disc, 1)
        o = self.env.observation_size
        mu_obs = self.skill_obs(jnp.zeros((1, o)), jnp.zeros((1,), jnp.int32))
        theta_obs = Obs(state=jnp.zeros((1, o)), goal=jnp.zeros((1,) + tuple(self.goal_spec.shape)))
        cap = self.config.buffer_capacity(self.T)
        state = GPIMState(
            mu=self.mu_sac.init(k_mu, mu_obs),
            theta=self.theta_sac.init(k_theta, theta_obs),
            disc=self.disc.init(k_disc),
            mu_buffer=buffer_init(self._mu_item(), cap, self.num_shards),
            theta_buffer=buffer_init(self._theta_item(), cap, self.num_shards),
            key=key,
            train_steps=jnp.zeros((), jnp.int32),
            env_steps=jnp.zeros((), jnp.int32),
        )
        if self.config.overlap_rollouts:  # the first π_θ episodes follow the initial π_μ's goals
            k_skill, k_roll, k_hold = jax.random.split(k_pending, 3)
            skill = jax.random.randint(k_skill, (self.config.num_envs,), 0, self.config.num_skills)
            views = self.goal_views_from(self.rollout_mu(state.mu.params, skill, k_roll))
            views, skill = self.hold_out(views, skill, k_hold)
            state = state.replace(pending_goal_views=views, pending_skill=skill)
        return state

    # -- Step I and Step II rollouts ------------------------------------------------------
    def mu_policy(self, params, skill, deterministic=False, speed=None):
        """π_μ(a|s, ω) for a batch of skills ``[B]`` (or a per-step schedule ``[T, B]``,
        ``config.skill_switch``), as ``policy(obs, t, key)`` for :func:`rollout`; ``speed [B]``
        scales each env's actions (``config.mu_speed_min``)."""
        onehot = self.mu_sac.encode_goal(params["encoder"], jax.nn.one_hot(skill, self.config.num_skills))

        def policy(obs, t, k):
            goal = onehot[jnp.minimum(t, skill.shape[0] - 1)] if skill.ndim == 2 else onehot
            action = self.mu_sac.act_from_features(params, SAC.join(obs, goal), k, deterministic)
            return action if speed is None else action * speed[:, None].astype(action.dtype)

        return policy

    def theta_policy(self, params, goal_views, deterministic=False):
        """π_θ(a|s̃, g) for goals rendered from ``goal_views`` (g_t at step t for trajectory
        goals; one goal, encoded once per episode, otherwise)."""
        if self.trajectory_goals:

            def policy(obs, t, k):
                return self.theta_act(params, goal_views[t], obs, k, deterministic)

        else:
            sac = self.theta_sac
            goal_feat = sac.encode_goal(params["encoder"], self.render(goal_views))

            def policy(obs, t, k):
                return sac.act_from_features(params, SAC.join(obs, goal_feat), k, deterministic)

        return policy

    def theta_act(self, params, goal_view, obs, key, deterministic=False):
        """π_θ(a|s̃, g) for one goal per env, rendered from ``goal_view [B, d]``."""
        sac = self.theta_sac
        goal_feat = sac.encode_goal(params["encoder"], self.render(goal_view))
        return sac.act_from_features(params, SAC.join(obs, goal_feat), key, deterministic)

    def theta_reset(self, key, goal_views):
        """s̃_0 ~ p_0 for each goal (given the goal's object, for envs that name objects)."""
        final_views = goal_views[-1] if self.trajectory_goals else goal_views
        return jax.vmap(self.env.reset_for_goal)(jax.random.split(key, final_views.shape[0]), final_views)

    def rollout_mu(self, params, skill, key, deterministic=False, speed=None) -> Trajectory:
        k_reset, k_roll = jax.random.split(key)
        s0 = reset_batch(self.env, k_reset, skill.shape[-1])
        _, traj = rollout(self.env, s0, self.mu_policy(params, skill, deterministic, speed), k_roll, self.T)
        return traj

    def goal_views_from(self, mu_traj: Trajectory) -> jax.Array:
        """What the goals are rendered from: ``[B, d]`` (final) or ``[T, B, d]`` (trajectory)."""
        if self.trajectory_goals:
            return mu_traj.next_view  # g_t = Render(s_{t+1})
        return mu_traj.next_view[-1]  # g = Render(s_T)

    def rollout_theta(self, params, goal_views, key, deterministic=False, s0=None) -> Trajectory:
        """Roll π_θ from fresh s̃_0 ~ p_0 (or the given initial states ``s0``), conditioned on
        goals rendered from ``goal_views``."""
        k_reset, k_roll = jax.random.split(key)
        if s0 is None:
            s0 = self.theta_reset(k_reset, goal_views)
        _, traj = rollout(self.env, s0, self.theta_policy(params, goal_views, deterministic), k_roll, self.T)
        return traj

    def rollout_both(self, mu_params, skill, theta_params, goal_views, key, speed=None):
        """Step I and Step II in one scan (``config.overlap_rollouts``): π_μ(a|s, ω) on B envs
        from s_0 ~ p_0 and π_θ(a|s̃, g) on B more, following goals rendered *earlier*
        (``goal_views``), step t of both in one batched env step. Returns ``(mu_traj,
        theta_traj)``. The env then runs T steps per train step instead of 2T."""
        k_mu, k_theta, k_roll = jax.random.split(key, 3)
        B = skill.shape[-1]
        s_mu, s_theta = reset_batch(self.env, k_mu, B), self.theta_reset(k_theta, goal_views)
        s0 = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), s_mu, s_theta)
        mu_pi, theta_pi = self.mu_policy(mu_params, skill, speed=speed), self.theta_policy(theta_params, goal_views)

        def policy(obs, t, k):
            k_a, k_b = jax.random.split(k)
            return jnp.concatenate([mu_pi(obs[:B], t, k_a), theta_pi(obs[B:], t, k_b)])

        _, traj = rollout(self.env, s0, policy, k_roll, self.T)
        return (jax.tree_util.tree_map(lambda x: x[:, :B], traj), jax.tree_util.tree_map(lambda x: x[:, B:], traj))

    def rollout_lockstep(self, mu_params, skill, theta_params, key, deterministic=False, s0=None, speed=None):
        """Step I and Step II of trajectory goals in one scan of T + 1 batched env steps.

        π_θ's step t follows g_t = Render(s_{t+1}), the state π_μ reaches at its step t; so
        iteration i steps π_μ's env (its step i) and π_θ's env (its step i − 1, following
        Render(s_i)) together, as one env step over a ``[2, B]`` batch. π_θ's env stands still at
        i = 0 and π_μ's step at i = T is dropped. π_θ sees exactly the goals of the sequential
        rollouts (no lag); the env runs T + 1 sequential steps instead of 2T. ``s0``: the initial
        ``(s_0, s̃_0)`` batches (default s_0, s̃_0 ~ p_0: the env's s̃_0 must not depend on the
        goal, ``env.goal_free_reset``). Returns ``(mu_traj, theta_traj, goal_views [T, B, d])``."""
        k_mu, k_theta, k_roll = jax.random.split(key, 3)
        B, T = skill.shape[-1], self.T
        if s0 is None:  # both batches in one vmapped reset (one copy of the env's reset to compile)
            keys = interleave(jax.random.split(k_mu, B), jax.random.split(k_theta, B))
            s_all = jax.vmap(self.env.reset)(keys)  # = reset_batch(env, k_mu, B), reset_batch(env, k_theta, B)
            s0 = tuple(jax.tree_util.tree_map(lambda x: deinterleave(x)[p], s_all) for p in (0, 1))
        mu_pi = self.mu_policy(mu_params, skill, deterministic, speed)
        # The env step over (s_μ, s̃) stacked each step as [2, B]. "nested" (default): a vmap of a
        # vmap. Measured on an H200 (session 23, benchmarks.step_variants, N = 128, image goals):
        # this rollout takes 0.77 s, against 1.18 s for one vmap over the 2·B envs interleaved in
        # the carry (sessions 9–22) and 1.04 s for a [B, 2] carry stepped through a flat vmap; all
        # three compute the same trajectories. "flat": the [2, B] stack reshaped to [2B] (the
        # same memory) for one vmap, which traces and lowers faster (config.lockstep_layout).
        if self.config.lockstep_layout == "flat":
            step_flat = jax.vmap(self.env.step)

            def step_both(s, a):
                merge = lambda x: x.reshape((2 * B,) + x.shape[2:])  # noqa: E731
                split = lambda x: x.reshape((2, B) + x.shape[1:])  # noqa: E731
                return jax.tree_util.tree_map(split, step_flat(jax.tree_util.tree_map(merge, s), merge(a)))
        else:
            step_both = jax.vmap(jax.vmap(self.env.step))
        view = jax.vmap(self.env.goal_view)

        def step(carry, xs):
            s_mu, s_theta = carry
            i, k = xs
            k_mu_a, k_theta_a = jax.random.split(k)
            goal_view = view(s_mu)  # Render(s_i): π_θ's goal g_{i-1}
            a_mu = mu_pi(s_mu.obs, i, k_mu_a)
            a_theta = self.theta_act(theta_params, goal_view, s_theta.obs, k_theta_a, deterministic)
            n_mu, n_theta = unstack(step_both(stack(s_mu, s_theta), jnp.stack([a_mu, a_theta])))
            n_theta = jax.tree_util.tree_map(lambda new, old: jnp.where(i > 0, new, old), n_theta, s_theta)
            out = (
                Trajectory(obs=s_mu.obs, action=a_mu, next_obs=n_mu.obs, next_view=view(n_mu), done=n_mu.done),
                Trajectory(obs=s_theta.obs, action=a_theta, next_obs=n_theta.obs, next_view=view(n_theta),
                           done=n_theta.done),
                goal_view,
            )
            return (n_mu, n_theta), out

        xs = (jnp.arange(T + 1, dtype=jnp.int32), jax.random.split(k_roll, T + 1))
        _, (mu_traj, theta_traj, goal_views) = jax.lax.scan(step, s0, xs)
        mu_traj = jax.tree_util.tree_map(lambda x: x[:T], mu_traj)
        theta_traj = jax.tree_util.tree_map(lambda x: x[1:], theta_traj)
        return mu_traj, theta_traj, goal_views[1:]

    def goal_distance(self, theta_traj: Trajectory, goal_views) -> jax.Array:
        """Normalised distance of π_θ to its goals, per env: final state (final mode) or
        trajectory average of the env's distance between view(s̃_{t+1}) and g_t (trajectory)."""
        if self.trajectory_goals:
            return self.env.goal_distance(theta_traj.next_view, goal_views).mean(0)
        return self.env.goal_distance(theta_traj.next_view[-1], goal_views)

    def allowed_goals(self, goal_views):
        """Which final goal views π_θ may train on: they render a goal (``env.goal_valid``) and
        lie outside ``config.holdout_goals``."""
        allowed = self.env.goal_valid(goal_views)
        if self.config.holdout_goals:
            allowed = allowed & ~self.env.in_goal_set(goal_views, self.config.holdout_goals)
        return allowed

    def hold_out(self, goal_views, skill, key):
        """Replace the goals that lie in ``config.holdout_goals``, or that the env says render to
        no goal (``env.goal_valid``), and their skills, by allowed goals of the same batch, so that
        π_θ never trains on the held-out set. (final goals only; a batch without one allowed goal
        is left as it is.)"""
        if self.trajectory_goals:
            return goal_views, skill
        allowed = self.allowed_goals(goal_views)
        other = jax.random.categorical(key, jnp.where(allowed, 0.0, -jnp.inf), shape=allowed.shape)
        src = jnp.where(allowed | ~allowed.any(), jnp.arange(allowed.shape[0]), other)
        return goal_views[src], skill[src]

    # -- replay ---------------------------------------------------------------------------
    def flatten(self, x: jax.Array) -> jax.Array:
        """``[T, B, ...] -> [T·B, ...]`` with env group s's items contiguous (group-major, then
        time, then env), the order ``buffer_add`` writes block by block; S = 1: ``flatten_time``."""
        s = self.num_shards
        if s == 1:
            return flatten_time(x)
        T, B = x.shape[:2]
        x = jnp.swapaxes(x.reshape((T, s, B // s) + x.shape[2:]), 0, 1)  # [S, T, B/S, ...]
        return x.reshape((-1,) + x.shape[3:])

    def switch_skills(self, skill, key):
        """``config.skill_switch``: skills ``[B]`` -> a schedule ``[T, B]``: with probability
        skill_switch an env's skill turns to ω' ~ p(ω) from a step τ ~ U{1..T-1} on."""
        T, B = self.T, skill.shape[0]
        k_on, k_new, k_tau = jax.random.split(key, 3)
        switch = jax.random.bernoulli(k_on, self.config.skill_switch, (B,))
        new = jax.random.randint(k_new, (B,), 0, self.config.num_skills)
        tau = jnp.where(switch, jax.random.randint(k_tau, (B,), 1, max(T, 2)), T)
        return jnp.where(jnp.arange(T)[:, None] < tau, skill, new).astype(skill.dtype)

    def per_step(self, skill):
        """Skills ``[B]`` (one per episode) or ``[T, B]`` (a schedule) as ``[T, B]``."""
        return jnp.broadcast_to(skill if skill.ndim == 2 else skill[None], (self.T, skill.shape[-1]))

    def _items(self, traj: Trajectory, skill):
        T, B = traj.done.shape
        flat = self.flatten
        items = {
            "obs": flat(traj.obs),
            "skill": flat(self.per_step(skill)),
            "action": flat(traj.action),
            "next_obs": flat(traj.next_obs),
            "next_view": flat(traj.next_view),
            "done": flat(traj.done),
        }
        if self.config.disc.time_input:
            items["t"] = flat(jnp.broadcast_to(jnp.arange(1, T + 1, dtype=jnp.int32)[:, None], (T, B)))
        return items

    def mu_items(self, traj: Trajectory, skill):
        """π_μ's replay items; with ``config.theta_mu_share`` each also carries what relabels it
        as a π_θ item of its own episode's goals: ``final_view``, its episode's last next_view
        (what g = Render(s_T) is rendered from), broadcast over T; or, for trajectory goals,
        ``next_goal_view``, the next step's next_view (g_{t+1} = Render(s_{t+2}), the last one
        repeated, as in :meth:`theta_items`). Its goal g_t = Render(s_{t+1}) is its own next_view."""
        items = self._items(traj, skill)
        if self.config.theta_mu_share:
            views = self.goal_views_from(traj)  # [B, d] (final) or [T, B, d] (trajectory)
            if self.trajectory_goals:
                items["next_goal_view"] = self.flatten(next_goal_views(views))
            else:
                items["final_view"] = self.flatten(jnp.broadcast_to(views[None], traj.next_view.shape))
        return items

    def theta_items(self, traj: Trajectory, skill, goal_views, goal_obs=None, key=None):
        """π_θ's replay items; ``goal_obs [T, B, o]``: the observations the goals were rendered
        from (π_μ's s_{t+1}; stored for ``theta_reward="l2_state"`` only); ``key`` draws the
        offsets j of ``theta_hindsight_horizon``."""
        items = self._items(traj, skill)
        if self.config.theta_reward == "l2_state":
            items["goal_obs"] = self.flatten(goal_obs)
        T, B = traj.done.shape
        if self.trajectory_goals:
            items["goal_view"] = self.flatten(goal_views)
            items["next_goal_view"] = self.flatten(next_goal_views(goal_views))
        else:
            items["goal_view"] = self.flatten(jnp.broadcast_to(goal_views[None], (T,) + goal_views.shape))
        k = self.config.theta_hindsight_horizon
        if self.config.theta_hindsight and k:  # s̃_{t+1+j}'s view, j ~ U{0..k-1}, clipped at T
            j = jax.random.randint(key, (T, B), 0, k)
            at = jnp.minimum(jnp.arange(T)[:, None] + j, T - 1)
            items["own_next_goal_view"] = self.flatten(jnp.take_along_axis(traj.next_view, at[..., None], axis=0))
        elif self.config.theta_hindsight:
            items["own_next_goal_view"] = self.flatten(next_goal_views(traj.next_view))
        return items

    def mu_as_theta(self, theta_b, mu_b):
        """``config.theta_mu_share``: π_θ's sampled batch ``theta_b`` (``batch_size`` items) with
        rows replaced by π_μ's sampled items ``mu_b`` (n items, sampled with n/S per buffer
        block), relabelled as π_θ items whose goal is their own episode's: its final view
        (goal_view = final_view), or with trajectory goals g_t = Render(s_{t+1}), its own next view
        (goal_view = next_view, next_goal_view its episode's next one, goal_obs its next_obs). The
        skill stays π_μ's, the one that reached it, so π_θ's reward on the row is the GPIM reward
        π_θ would get had it acted as π_μ did; they are valid off-policy π_θ transitions, since both
        policies start from p_0 in the same env. An item replaces
        a row only where its goal is allowed (:meth:`allowed_goals`, as in :meth:`hold_out`);
        elsewhere π_θ's own item stays.
        Replaced rows: the first n/S of each of the S blocks of ``theta_b`` (the first n when
        S = 1), so each block's rows come from the same buffer block (and device).
        Returns ``(batch, used bool[n])``."""
        if self.trajectory_goals:  # g_t = Render(s_{t+1}): its own next view, rendered from its next_obs
            goal = mu_b["next_view"]
            relabelled = {**mu_b, "goal_view": goal, "goal_obs": mu_b["next_obs"],
                          "own_next_goal_view": mu_b["next_goal_view"]}  # (for theta_hindsight's field)
        else:
            goal = mu_b["final_view"]
            relabelled = {**mu_b, "goal_view": goal}
        used = self.allowed_goals(goal)
        relabelled = {k: relabelled[k] for k in theta_b}
        s, n = self.num_shards, used.shape[0]

        def merge(th, mu):
            blocks = th.reshape((s, th.shape[0] // s) + th.shape[1:])
            head = blocks[:, : n // s].reshape((n,) + th.shape[1:])
            head = jnp.where(used.reshape((n,) + (1,) * (th.ndim - 1)), mu.astype(th.dtype), head)
            blocks = jnp.concatenate([head.reshape((s, n // s) + th.shape[1:]), blocks[:, n // s:]], axis=1)
            return blocks.reshape(th.shape)

        return {k: merge(theta_b[k], relabelled[k]) for k in theta_b}, used

    def hindsight(self, disc_params, theta_b):
        """``config.theta_hindsight``: π_θ's sampled batch with its last n/S rows of each of the
        S blocks relabelled with the goals of π_θ's own rollout: g_t = Render(s̃_{t+1}), its own
        next view (goal_view = next_view, next_goal_view = own_next_goal_view, goal_obs =
        next_obs), and as skill ω̂ = argmax_ω q_φ(ω|s̃_{t+1}), the skill q_φ says drew that view.
        With ``theta_hindsight_horizon`` the goal is the stored later view, as g_t and g_{t+1},
        and ω̂ q_φ's skill for it.
        Rows whose new goal is not allowed (:meth:`allowed_goals`) keep their own goal. Returns
        ``(batch, used bool[batch_size])``: which rows were relabelled."""
        if self.config.theta_hindsight_horizon:  # a later view of the episode, held as g_t and g_{t+1}
            view = next_view = theta_b["own_next_goal_view"]
        else:
            view, next_view = theta_b["next_view"], theta_b["own_next_goal_view"]
        skill = jnp.argmax(self.disc.log_probs(disc_params, self.disc_view(view, theta_b.get("t"))), -1)
        relabelled = {**theta_b, "goal_view": view, "next_goal_view": next_view,
                      "skill": skill.astype(theta_b["skill"].dtype)}
        if "goal_obs" in theta_b:  # (the later observation is not stored: l2_state gets the next one)
            relabelled["goal_obs"] = theta_b["next_obs"]
        s, n, rows = self.num_shards, self.config.hindsight_items, view.shape[0]
        tail = (jnp.arange(rows) % (rows // s)) >= rows // s - n // s  # the last n/S rows of each block
        used = tail & self.allowed_goals(view)

        def merge(th, new):
            return jnp.where(used.reshape((rows,) + (1,) * (th.ndim - 1)), new.astype(th.dtype), th)

        out = {k: merge(theta_b[k], relabelled[k]) for k in theta_b}
        return out, used

    def goalless_on(self, env_steps, skill):
        """Whether ``disc.goalless_log_q`` scores skill ω's views at no goal yet (shaped like
        ``skill``; None: always, when set): from goalless_after + ω·goalless_stagger env steps on."""
        after, stagger = self.config.disc.goalless_after, self.config.disc.goalless_stagger
        if after == 0 and stagger == 0:
            return None
        return env_steps >= after + skill * stagger

    def mu_batch(self, disc_params, b, goalless_on=None) -> Transition:
        return Transition(
            obs=self.skill_obs(b["obs"], b["skill"]),
            action=b["action"],
            reward=self.disc.reward(disc_params, self.disc_view(b["next_view"], b.get("t")), b["skill"],
                                    explore=True, goalless_on=goalless_on),
            discount=1.0 - b["done"],
            next_obs=Obs(state=b["next_obs"], goal=None),  # same skill
        )

    def theta_batch(self, disc_params, b, goalless_on=None) -> Transition:
        if self.config.theta_reward == "constant":  # ablation: q_φ does not teach π_θ
            reward = jnp.zeros_like(b["done"])
        elif self.config.theta_reward == "l2":  # baseline: distance of view(s̃') to the goal's view
            reward = -self.env.goal_distance(b["next_view"], b["goal_view"])
        elif self.config.theta_reward == "l2_state":  # the paper's L2 Distance, on whole observations
            reward = -jnp.sum(jnp.square(b["next_obs"] - b["goal_obs"]), -1) / self.config.l2_sigma
        elif self.config.theta_reward == "posterior":  # averaged over q_φ(·|goal view), not read at ω
            reward = self.disc.posterior_reward(disc_params, self.disc_view(b["next_view"], b.get("t")),
                                                self.goal_disc_view(b["goal_view"], b.get("t")), goalless_on)
        else:
            reward = self.disc.reward(disc_params, self.disc_view(b["next_view"], b.get("t")), b["skill"],
                                      goalless_on=goalless_on)
        next_goal = self.theta_goals(b["next_goal_view"]) if self.trajectory_goals else None
        return Transition(
            obs=Obs(state=b["obs"], goal=self.theta_goals(b["goal_view"])),
            action=b["action"],
            reward=reward,
            discount=1.0 - b["done"],
            next_obs=Obs(state=b["next_obs"], goal=next_goal),
        )

    @staticmethod
    def encoded(sac: SAC, tr: Transition) -> Transition:
        """``tr`` with its goals replaced by ``sac``'s goal features (explicit in next_obs too);
        for the parameter-free encoders of ``fuse`` only."""
        goal = sac.encode_goal({}, tr.obs.goal)
        nxt = goal if tr.next_obs.goal is None else sac.encode_goal({}, tr.next_obs.goal)
        return tr.replace(obs=Obs(tr.obs.state, goal), next_obs=Obs(tr.next_obs.state, nxt))

    def pair_update(self, pair: SACState, mu_tr: Transition, theta_tr: Transition, keys):
        """π_μ's and π_θ's SAC updates at once (``fuse``): one ``vmap`` of the same update over
        the stacked states ``pair`` and the stacked batches, whose goals arrive already encoded
        (parameter-free encoders). Returns ``(pair, (mu metrics, θ metrics))``."""
        batch = stack(self.encoded(self.mu_sac, mu_tr), self.encoded(self.theta_sac, theta_tr))
        pair, m = jax.vmap(self.pair_sac.update)(pair, batch, keys)
        return pair, unstack(m)

    # -- Algorithm 1 ----------------------------------------------------------------------
    def collect(self, state: GPIMState, skill: jax.Array, k_mu, k_theta, k_hold, speed=None):
        """Steps I and II of one train step and the render between them: π_μ's rollouts with
        skills ``skill`` from s_0 ~ p_0, goals rendered from the states it reached, and π_θ's
        rollouts towards them from s̃_0 ~ p_0 (in lockstep, or beside the previous step's goals
        with ``overlap_rollouts``). Returns ``(mu_traj, theta_traj, theta_views, theta_skill,
        pending)``: π_θ's goals as views (what the goals were rendered from), their skills, and
        the goals left for the next train step (``(None, None)`` unless overlapping). ``speed
        [B]``: π_μ's action scale per env (``config.mu_speed_min``; None: 1)."""

        def envs(x, axis=0):  # the env axis split over the mesh (no-op on one device)
            return parallel.constrain_envs(x, self.mesh, axis)

        if self.config.overlap_rollouts:
            # Step II of the previous iteration's goals runs beside this iteration's Step I
            theta_views, theta_skill = state.pending_goal_views, state.pending_skill
            mu_traj, theta_traj = self.rollout_both(state.mu.params, skill, state.theta.params, theta_views, k_mu,
                                                  speed=speed)
            mu_traj, theta_traj = envs(mu_traj, 1), envs(theta_traj, 1)
            pending = self.hold_out(self.goal_views_from(mu_traj), skill, k_hold)  # for the next iteration
        elif self.lockstep:
            # Step I, render g_t = Render(s_{t+1}), Step II: π_θ one env step behind π_μ, one scan
            mu_traj, theta_traj, theta_views = self.rollout_lockstep(
                state.mu.params, skill, state.theta.params, k_mu, speed=speed
            )
            mu_traj, theta_traj, theta_views = envs(mu_traj, 1), envs(theta_traj, 1), envs(theta_views, 1)
            theta_skill = skill  # trajectory goals hold nothing out
            pending = (None, None)
        else:
            # Step I: π_μ from s_0 ~ p_0
            mu_traj = envs(self.rollout_mu(state.mu.params, skill, k_mu, speed=speed), 1)
            # Render goals from the states π_μ reached
            goal_views = self.goal_views_from(mu_traj)
            theta_views, theta_skill = self.hold_out(goal_views, skill, k_hold)
            theta_views, theta_skill = envs(theta_views, theta_views.ndim - 2), envs(theta_skill, theta_skill.ndim - 1)
            # Step II: π_θ from s̃_0 ~ p_0, conditioned on the rendered goals
            theta_traj = envs(self.rollout_theta(state.theta.params, theta_views, k_theta), 1)
            pending = (None, None)
        return mu_traj, theta_traj, theta_views, theta_skill, pending

    def draws(self, key, mu_buffer, theta_buffer):
        """One update's random draws from its key: the replay slots it reads and the two SAC
        updates' keys. They depend on the buffers only through their sizes, which an update loop
        does not change, so ``learn`` draws every update's at once before its loop (on a GPU, the
        loop's dependent chain then starts at the replay reads, not at a key split)."""
        cfg = self.config
        k_mb, k_mu_upd, k_tb, k_th_upd = jax.random.split(key, 4)
        d = {"mb": buffer_indices(mu_buffer, k_mb, cfg.sac.batch_size),
             "tb": buffer_indices(theta_buffer, k_tb, cfg.sac.batch_size), "mu_upd": k_mu_upd, "th_upd": k_th_upd}
        if cfg.theta_mu_share:
            d["share"] = buffer_indices(mu_buffer, jax.random.fold_in(k_tb, 1), cfg.mu_share_items)
        return d

    def learn_step(self, carry, key, mu_buffer, theta_buffer, env_steps, draws=None):
        """One update of the three learners on fresh replay batches: q_φ's SGD step on π_μ's
        data, then π_μ's and π_θ's SAC updates: π_μ's rewards from q_φ before q_φ's step, π_θ's
        too with ``parallel_disc`` (the default; without it, from q_φ after its step).
        ``carry`` is ``(mu, theta, disc)``; with ``fuse``, ``mu`` holds both SAC states stacked
        and ``theta`` is unused. ``draws`` (``self.draws(key, …)``, the default) replaces ``key``.
        Returns ``(carry, metrics)``."""
        cfg = self.config
        mu, theta, disc = carry
        d = self.draws(key, mu_buffer, theta_buffer) if draws is None else draws
        k_mu_upd, k_th_upd = d["mu_upd"], d["th_upd"]
        mb = buffer_take(mu_buffer, d["mb"])
        on = self.goalless_on(env_steps, mb["skill"])  # disc.goalless_after
        mu_tr = self.mu_batch(disc.params, mb, on)  # r = log q_φ(ω|s') − log p(ω), q_φ before its step
        # q_φ: one SGD step on π_μ's data only
        disc_before = disc
        disc, d_m = self.disc.update(disc, self.disc_view(mb["next_view"], mb.get("t")), mb["skill"], on)
        reward_disc = disc_before if cfg.parallel_disc else disc  # the q_φ that rewards π_θ
        tb = buffer_take(theta_buffer, d["tb"])
        share_m = {}
        if cfg.theta_mu_share:  # some rows: π_μ's items, relabelled with their own episode's goal
            mu_b = buffer_take(mu_buffer, d["share"])
            tb, used = self.mu_as_theta(tb, mu_b)
            share_m = {"theta/mu_share_used": used.sum() / cfg.sac.batch_size}
        if cfg.theta_hindsight:  # the last rows: π_θ's own items, relabelled with its own rollout's goals
            tb, used = self.hindsight(reward_disc.params, tb)
            share_m["theta/hindsight_used"] = used.sum() / cfg.sac.batch_size
        theta_tr = self.theta_batch(reward_disc.params, tb, self.goalless_on(env_steps, tb["skill"]))
        # (π_θ's r̃ = log q_φ(ω|s̃') − log p(ω))
        if self.fuse:  # π_μ's and π_θ's SAC updates as one vmapped update
            mu, (mu_m, th_m) = self.pair_update(mu, mu_tr, theta_tr, jnp.stack([k_mu_upd, k_th_upd]))
        else:
            mu, mu_m = self.mu_sac.update(mu, mu_tr, k_mu_upd)
            theta, th_m = self.theta_sac.update(theta, theta_tr, k_th_upd)
        m = {**{f"mu/{k}": v for k, v in mu_m.items()}, **d_m,
             **{f"theta/{k}": v for k, v in th_m.items()}, "theta/reward": theta_tr.reward.mean(), **share_m}
        return (mu, theta, disc), m

    def learn(self, mu: SACState, theta: SACState, disc, mu_buffer, theta_buffer, env_steps, key):
        """``updates_per_step`` learn steps in one ``lax.scan`` (unrolled ``update_unroll``
        times). A pure function of the learners and the two replay buffers, usable on its own.
        Returns ``(mu, theta, disc, metrics)``, each metric stacked over the updates (with
        ``metrics_every`` k > 1: over its updates_per_step / k readings)."""
        cfg = self.config
        layout = []  # the metrics' tree and dtypes, found when the loop body is traced

        def step(carry, d):
            carry, m = self.learn_step(carry, None, mu_buffer, theta_buffer, env_steps, draws=d)
            # the scalar metrics leave each trip as one vector: one write into the scan's output
            # per update instead of one per metric (on a GPU, each write is a kernel)
            leaves, tree = jax.tree_util.tree_flatten(m)
            layout[:] = [tree, [jnp.result_type(x) for x in leaves]]
            chex.assert_rank(leaves, 0)
            return carry, jnp.stack([jnp.asarray(x, jnp.float32) for x in leaves])

        # every update's replay slots and SAC keys, drawn before the loop (the same draws, update
        # by update, as learn_step draws from that update's key); with metrics_every k > 1, the
        # draws of the U / k metrics readings after them, in the same vmapped call (one copy of the
        # draws' random ops in the program). JAX's split is partitionable (its default), so the
        # first U keys of split(key, U + U / k) are split(key, U): the updates' draws do not depend on k.
        n_updates = cfg.updates_per_step
        n_reads = n_updates // cfg.metrics_every if cfg.metrics_every > 1 else 0
        drawn = jax.vmap(lambda k: self.draws(k, mu_buffer, theta_buffer))(jax.random.split(key, n_updates + n_reads))
        draws = jax.tree_util.tree_map(lambda x: x[:n_updates], drawn)
        carry = (stack(mu, theta), None, disc) if self.fuse else (mu, theta, disc)
        if cfg.metrics_every > 1:  # chunks of k quiet updates, each followed by one metrics reading
            k = cfg.metrics_every
            chunked = jax.tree_util.tree_map(lambda x: x.reshape((-1, k) + x.shape[1:]), draws)
            reads = jax.tree_util.tree_map(lambda x: x[n_updates:], drawn)

            def quiet(c, d):  # an update whose metrics nothing reads: XLA computes none of them
                return self.learn_step(c, None, mu_buffer, theta_buffer, env_steps, draws=d)[0], None

            def chunk(c, xs):
                d_k, d_read = xs
                c, _ = jax.lax.scan(quiet, c, d_k, unroll=cfg.update_unroll)
                return c, step(c, d_read)[1]  # the trial update's metrics; its learners are dropped

            carry, packed = jax.lax.scan(chunk, carry, (chunked, reads))
        else:
            carry, packed = jax.lax.scan(step, carry, draws, unroll=cfg.update_unroll)
        if self.fuse:
            pair, _, disc = carry
            mu, theta = unstack(pair)
        else:
            mu, theta, disc = carry
        tree, dtypes = layout
        upd_m = jax.tree_util.tree_unflatten(tree, [packed[:, i].astype(d) for i, d in enumerate(dtypes)])
        return mu, theta, disc, upd_m

    def rollout_phase(self, state: GPIMState):
        """Steps I and II of one train step and the buffer inserts: ω ~ p(ω), π_μ's rollouts,
        the goals rendered from them, π_θ's rollouts towards them, both rollouts into their
        replay buffers. Pure. Returns ``(state, rollout)``: ``state`` with the new buffers and
        key (its learners and counters untouched) and ``rollout``, what Step III and the metrics
        read of the rollouts (:meth:`learn_phase`). ``train_step`` is ``learn_phase`` after it."""
        cfg = self.config
        key, k_skill, k_mu, k_theta, k_upd = jax.random.split(state.key, 5)
        k_hold = jax.random.fold_in(k_theta, 1)

        # 2. ω ~ p(ω)
        skill = jax.random.randint(k_skill, (cfg.num_envs,), 0, cfg.num_skills)
        if cfg.skill_switch:  # some episodes switch to ω' at a random step: a [T, B] schedule
            skill = self.switch_skills(skill, jax.random.fold_in(k_skill, 1))
        skill = parallel.constrain_envs(skill, self.mesh, skill.ndim - 1)
        speed = None  # π_μ's episodes at random speeds: actions scaled by c ~ U[mu_speed_min, 1]
        if cfg.mu_speed_min < 1.0:
            speed = parallel.constrain_envs(jax.random.uniform(
                jax.random.fold_in(k_skill, 2), (cfg.num_envs,), minval=cfg.mu_speed_min, maxval=1.0), self.mesh)
        # Steps I and II: π_μ's rollouts, their goals, π_θ's rollouts towards them
        mu_traj, theta_traj, theta_views, theta_skill, pending = self.collect(state, skill, k_mu, k_theta, k_hold,
                                                                              speed)

        mu_buffer = buffer_add(state.mu_buffer, self.mu_items(mu_traj, skill))
        # (trajectory goals: g_t = Render(s_{t+1}), rendered from π_μ's next_obs at t)
        goal_obs = mu_traj.next_obs if self.trajectory_goals else None
        theta_buffer = buffer_add(state.theta_buffer,
                                  self.theta_items(theta_traj, theta_skill, theta_views, goal_obs,
                                                   jax.random.fold_in(k_theta, 2)))
        rollout = {
            "skill": skill, "theta_skill": theta_skill, "theta_views": theta_views, "k_upd": k_upd,
            "mu_next_view": mu_traj.next_view, "theta_next_view": theta_traj.next_view,
            "delta_r": self.goal_distance(theta_traj, theta_views).mean(),
        }
        state = state.replace(mu_buffer=mu_buffer, theta_buffer=theta_buffer, key=key,
                              pending_goal_views=pending[0], pending_skill=pending[1])
        return state, rollout

    def learn_phase(self, state: GPIMState, rollout: dict):
        """Step III of one train step, after :meth:`rollout_phase`: q_φ, π_μ and π_θ learn from
        their replay buffers; then the step's metrics and counters. Pure. Returns ``(state,
        metrics)``."""
        cfg = self.config
        skill, theta_skill, theta_views = rollout["skill"], rollout["theta_skill"], rollout["theta_views"]
        # Step III: q_φ, π_μ and π_θ learn from their replay buffers
        mu, theta, disc, upd_m = self.learn(state.mu, state.theta, state.disc, state.mu_buffer, state.theta_buffer,
                                            state.env_steps, rollout["k_upd"])
        metrics = jax.tree_util.tree_map(jnp.mean, upd_m)
        metrics["mu/rollout_reward"] = self.disc.reward(disc.params, self.disc_view(rollout["mu_next_view"]),
                                                        self.per_step(skill),
                                                        goalless_on=self.goalless_on(state.env_steps, skill)).mean()
        theta_on = self.goalless_on(state.env_steps, theta_skill)
        theta_next_view = self.disc_view(rollout["theta_next_view"])
        if cfg.theta_reward == "posterior":
            metrics["theta/rollout_reward"] = self.disc.posterior_reward(  # final goals: [B] broadcast over T
                disc.params, theta_next_view, self.goal_disc_view(theta_views), theta_on).mean()
        else:
            metrics["theta/rollout_reward"] = self.disc.reward(disc.params, theta_next_view,
                                                               self.per_step(theta_skill), goalless_on=theta_on).mean()
        metrics["delta_r"] = rollout["delta_r"]
        if cfg.disc.ensemble > 1:
            metrics["disc_disagreement"] = self.disc.disagreement(
                disc.params, self.disc_view(rollout["mu_next_view"])).mean()

        new_state = state.replace(
            mu=mu,
            theta=theta,
            disc=disc,
            train_steps=state.train_steps + 1,
            env_steps=state.env_steps + cfg.env_steps_per_train_step(self.T),
        )
        return new_state, metrics

    def train_step(self, state: GPIMState):
        """Algorithm 1, one iteration: Steps I and II (:meth:`rollout_phase`), then Step III
        (:meth:`learn_phase`). Pure. Returns ``(state, metrics)``."""
        state, rollout = self.rollout_phase(state)
        return self.learn_phase(state, rollout)


def next_goal_views(goal_views):
    """Trajectory goal views ``[T, B, d]`` -> the next step's, g_{t+1}'s (the last one repeated)."""
    return jnp.concatenate([goal_views[1:], goal_views[-1:]], axis=0)


def stack(a, b):
    """Two pytrees of one structure -> one with a leading axis of 2."""
    return jax.tree_util.tree_map(lambda x, y: jnp.stack([x, y]), a, b)


def unstack(pair):
    return jax.tree_util.tree_map(lambda x: x[0], pair), jax.tree_util.tree_map(lambda x: x[1], pair)


def interleave(a, b):
    """``[B, ...]`` twice -> ``[2B, ...]`` as a_0, b_0, a_1, b_1, ...: one batch of both
    policies' envs in which a split of the env axis into blocks stays a split of B (the lockstep
    rollout's reset: env b's two initial states come from the keys at 2b and 2b + 1)."""
    return jnp.stack([a, b], 1).reshape((2 * a.shape[0],) + a.shape[1:])  # (not -1: size-0 leaves)


def deinterleave(x):
    """The inverse of :func:`interleave`: ``(x[0::2], x[1::2])``."""
    x = x.reshape((x.shape[0] // 2, 2) + x.shape[1:])  # (not -1: MJX states have size-0 leaves)
    return x[:, 0], x[:, 1]


def init_state(config: GPIMConfig, env: GoalEnv, key: jax.Array | None = None) -> GPIMState:
    """A fresh train state; jitted, so that no two leaves share a buffer (the step donates them).
    With data parallelism on it is created sharded on the mesh (``parallel.state_shardings``)."""
    key = jax.random.PRNGKey(config.seed) if key is None else key
    gpim = GPIM(config, env)
    if gpim.mesh is None:
        return jax.jit(gpim.init)(key)
    shardings = parallel.state_shardings(jax.eval_shape(gpim.init, key), gpim.mesh)
    return jax.jit(gpim.init, out_shardings=shardings)(key)


def make_train_step(config: GPIMConfig, env: GoalEnv):
    """``train_step(state) -> (state, metrics)``: Algorithm 1, one iteration, pure."""
    return GPIM(config, env).train_step


def make_train_call(config: GPIMConfig, env: GoalEnv, num_steps: int | None = None):
    """A jitted, state-donating call that scans ``num_steps`` train steps (default
    ``config.steps_per_call``) and returns the state and the metrics averaged over them.
    With data parallelism on, the state goes in and comes out with ``parallel.state_shardings``
    (as ``init_state`` makes it; ``parallel.shard_state`` places any other) and the metrics
    replicated: one compiled SPMD program for all calls."""
    n = config.steps_per_call if num_steps is None else num_steps
    gpim = GPIM(config, env)

    def call(state: GPIMState):
        state, metrics = jax.lax.scan(lambda s, _: gpim.train_step(s), state, None, length=n)
        return state, jax.tree_util.tree_map(lambda m: m.mean(0), metrics)

    if gpim.mesh is None:
        return jax.jit(call, donate_argnums=0)
    shardings = parallel.state_shardings(jax.eval_shape(gpim.init, jax.random.PRNGKey(0)), gpim.mesh)
    return jax.jit(call, in_shardings=(shardings,), out_shardings=(shardings, parallel.replicated(gpim.mesh)),
                   donate_argnums=0)
