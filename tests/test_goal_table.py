"""encoder.goal_table: π_θ's batches carry goal indices and E encodes the env's finite goal table
once and gathers. It must give the same goals, the same z and the same update as rendering each
goal, and refuse, before any compile, configs it cannot serve."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs import make_env
from gpim_jax.config import ConfigError, EncoderConfig, GPIMConfig, SACConfig
from gpim_jax.sac import Obs, Transition
from gpim_jax.train_step import GPIM


def _image_config(goal_table: bool, **encoder):
    """colour_shape with image goals and the factorised β-VAE (small plain networks: the table is
    the encoder's business, whatever π_θ's networks are)."""
    enc = EncoderConfig(kind="vae", foreground=True, factorised=True, vae_batch=8, goal_table=goal_table, **encoder)
    return GPIMConfig(env="colour_shape", goal_render="image", encoder=enc, sac=SACConfig(hidden=32, layers=1, batch_size=16))


def test_colour_shape_goal_table_renders_every_goal_in_every_mode():
    env = make_env("colour_shape")

    @jax.jit
    def renders(key):
        k_reset, k_agent, k_views = jax.random.split(key, 3)
        states = jax.vmap(env.reset)(jax.random.split(k_reset, 64))  # goal views of real layouts
        agents = jax.random.uniform(k_agent, (64, 2), minval=0.0, maxval=env.size)
        real = jax.vmap(lambda s, a: env.goal_view(env.state_from_layout(a, s.pipeline_state["combos"],
                                                                         s.pipeline_state["obj_pos"])))(states, agents)
        views = jnp.concatenate([real, env.sample_goal_views(k_views, 16)])
        table, index = env.goal_table_views(), env.goal_index(views)
        out = {}
        for mode in env.render_modes:
            render = jax.vmap(lambda v, m=mode: env.render_goal(v, m))
            out[mode] = (render(views), render(table)[index])
        return out, index

    out, index = renders(jax.random.PRNGKey(0))
    assert index.dtype == np.int32 and len(np.unique(np.asarray(index))) == 4  # every goal occurs
    for mode, (direct, gathered) in out.items():
        np.testing.assert_array_equal(np.asarray(direct), np.asarray(gathered), err_msg=mode)


def test_table_update_matches_the_rendered_update():
    """One π_θ SAC update (critic + E by Q loss and Dis_loss, actor, α, targets) from one state on
    one batch: goals as rendered images vs as table indices. With vae_alpha = 0 Dis_loss is the KL
    alone, which has no sampled z, so the two updates must agree to float rounding."""
    plain, table = (GPIM(_image_config(t, vae_alpha=0.0), make_env("colour_shape")) for t in (False, True))
    env, n = plain.env, 16
    state = jax.jit(lambda k: plain.theta_sac.init(k, Obs(state=jnp.zeros((1, env.observation_size)),
                                                          goal=plain.render(env.sample_goal_views(k, 1)))))(
        jax.random.PRNGKey(1))

    def batch(g, key):
        k = jax.random.split(key, 5)
        views = env.sample_goal_views(k[0], n)
        obs = jax.random.normal(k[1], (n, env.observation_size))
        return Transition(obs=Obs(state=obs, goal=g.theta_goals(views)),
                          action=jax.random.uniform(k[2], (n, env.action_size), minval=-1.0, maxval=1.0),
                          reward=jax.random.normal(k[3], (n,)), discount=jnp.ones((n,)),
                          next_obs=Obs(state=jax.random.normal(k[4], (n, env.observation_size)), goal=None))

    @jax.jit
    def both(state, key):
        bp, bt = batch(plain, key), batch(table, key)
        return bt.obs.goal, plain.theta_sac.update(state, bp, key), table.theta_sac.update(state, bt, key)

    goals, (sp, mp), (st, mt) = both(state, jax.random.PRNGKey(2))
    assert goals.dtype == np.int32 and goals.shape == (n,)
    # the reconstruction is reported (not trained on) at α = 0, from z samples drawn per table goal
    mp.pop("vae_recon"), mt.pop("vae_recon")
    for a, b in zip(jax.tree_util.tree_leaves((sp, mp)), jax.tree_util.tree_leaves((st, mt))):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-4, atol=1e-6)
    # E was trained (not a no-op update that would agree trivially)
    moved = [not np.allclose(a, b) for a, b in zip(jax.tree_util.tree_leaves(state.params["encoder"]),
                                                   jax.tree_util.tree_leaves(st.params["encoder"]))]
    assert any(moved)


def test_encoder_reads_table_indices_as_the_goals_they_name():
    """z of an index is z of the goal it names; Dis_loss weights each table goal by its share of
    the batch (with σ² at its floor z ≈ μ, so the loss of indices ≈ the loss of their goals)."""
    g = GPIM(_image_config(True), make_env("colour_shape"))
    enc, env = g.theta_sac.encoder, g.env
    views = env.view_of_combo(jnp.array([1] * 9 + [2]))  # shares 0 / 0.9 / 0.1 / 0

    @jax.jit
    def features(key):
        images, index = g.render(views), g.theta_goals(views)
        params = enc.init(key, images)
        floor = {k: {"bias": jnp.full_like(v["bias"], -50.0), "kernel": jnp.zeros_like(v["kernel"])}
                 for k, v in params["params"].items() if k in ("colour_heads_1", "shape_heads_1")}
        params = {"params": {**params["params"], **floor}}
        loss = lambda goal: enc.apply(params, goal, key, method="loss")[1]  # noqa: E731
        return enc.apply(params, images), enc.apply(params, index), loss(images), loss(index)

    direct, gathered, loss_direct, loss_index = features(jax.random.PRNGKey(3))
    np.testing.assert_allclose(np.asarray(direct), np.asarray(gathered), rtol=1e-5, atol=1e-6)
    for name in ("vae_recon", "vae_kl"):
        np.testing.assert_allclose(float(loss_direct[name]), float(loss_index[name]), rtol=2e-3)


def test_goal_table_is_checked_before_any_compile():
    with pytest.raises(ConfigError, match="needs an env whose goals are a finite set"):
        GPIM(GPIMConfig(env="nav2d", goal_render="image", encoder=EncoderConfig(kind="vae", goal_table=True)),
             make_env("nav2d"))
    with pytest.raises(ConfigError, match="needs encoder.kind vae"):
        GPIM(GPIMConfig(env="colour_shape", goal_render="image", encoder=EncoderConfig(kind="spatial_softmax", goal_table=True)),
             make_env("colour_shape"))
    enc = GPIM(_image_config(True), make_env("colour_shape")).theta_sac.encoder
    with pytest.raises(ValueError, match="need a goal table"):
        dataclasses.replace(enc, table=None).init(jax.random.PRNGKey(0), jnp.zeros((2,), jnp.int32))
