"""sac.goal_linear: actor and critics affine in the goal features (networks.GoalLinear)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gpim_jax.config import SACConfig, preset, with_overrides
from gpim_jax.sac import SAC, DiscreteSAC, Obs
from gpim_jax.train_step import GPIM
from envs import env_from_config

S, G = 5, 2


def outputs(sac, params, state, goal):
    feats = sac.join(state, sac.encode_goal(params["encoder"], goal))
    actor = sac.actor.apply(params["actor"], feats)
    actor = jnp.concatenate(actor, -1) if isinstance(actor, tuple) else actor
    if isinstance(sac, DiscreteSAC):
        critic = sac.critic.apply(params["critic"], feats)
    else:
        critic = sac.critic.apply(params["critic"], feats, jnp.full(state.shape[:1] + (sac.action_size,), 0.3))
    return actor, critic


@pytest.mark.parametrize("cls", [SAC, DiscreteSAC])
def test_held_out_code_gets_the_affine_combination_of_trained_codes(cls):
    sac = cls(SACConfig(hidden=16, goal_linear=True), 3, state_size=S)
    plain = cls(SACConfig(hidden=16), 3)

    @jax.jit
    def run(k_state, k_init):  # both networks' outputs for each code (one program)
        state = jax.random.normal(k_state, (4, S))
        codes = {c: jnp.broadcast_to(jnp.array(c, jnp.float32), (4, G)) for c in [(0, 0), (1, 0), (0, 1), (1, 1)]}
        outs = []
        for net in (sac, plain):
            params = net.init(k_init, Obs(state[:1], jnp.zeros((1, G)))).params
            outs.append({c: outputs(net, params, state, g) for c, g in codes.items()})
        return outs

    out, po = jax.tree_util.tree_map(np.asarray, run(jax.random.PRNGKey(1), jax.random.PRNGKey(0)))
    for i in range(2):  # actor, critic
        combo = out[(1, 0)][i] + out[(0, 1)][i] - out[(0, 0)][i]
        np.testing.assert_allclose(out[(1, 1)][i], combo, atol=1e-4)
    # ... which a plain concat network does not do
    gap = np.abs(po[(1, 1)][0] - (po[(1, 0)][0] + po[(0, 1)][0] - po[(0, 0)][0])).max()
    assert gap > 1e-3


def test_needs_the_state_width():
    with pytest.raises(ValueError, match="state_size"):
        SAC(SACConfig(goal_linear=True), 2).actor


def test_a_goal_linear_train_step_runs_and_is_finite():
    cfg = with_overrides(preset("fourrooms"), {"num_envs": 4, "updates_per_step": 2, "sac": {"goal_linear": True}})
    gpim = GPIM(cfg, env_from_config(cfg))
    state, m = jax.jit(lambda key: gpim.train_step(gpim.init(key)))(jax.random.PRNGKey(0))  # (one program)
    assert all(np.isfinite(float(v)) for v in m.values())
    assert "GoalLinear_0" in state.theta.params["actor"]["params"]
