"""config.theta_hindsight: the last rows of π_θ's SAC batch are π_θ's own transitions relabelled
with the goals its own rollout renders (g_t = Render(s̃_{t+1}), g_{t+1} = Render(s̃_{t+2}), stored
as ``own_next_goal_view``) and the skill q_φ assigns to s̃_{t+1}."""

import jax
import numpy as np
import pytest

from tests.conftest import tiny_config
from envs import make_env
from gpim_jax.config import ConfigError, DiscConfig
from gpim_jax.train_step import GPIM, init_state, make_train_call, make_train_step


@pytest.fixture(scope="module")
def nav():
    return make_env("nav2d")


def _cfg(**kw):
    base = dict(env="nav2d", goal_render="state", goal_mode="trajectory", theta_hindsight=0.5)
    base.update(kw)
    return tiny_config(**base)


@pytest.fixture(scope="module")
def filled(nav):
    """The default hindsight config (H = 0.5, no updates), filled by one train step."""
    cfg = _cfg(updates_per_step=0)
    return (cfg,) + _filled(cfg, nav)


def _filled(cfg, env):
    """GPIM, its state after one train step without updates, π_θ's first 16 buffer rows."""
    gpim = GPIM(cfg, env)
    state, _ = jax.jit(make_train_step(cfg, env))(init_state(cfg, env))
    th = jax.tree_util.tree_map(lambda x: np.asarray(x)[:16], state.theta_buffer.data)
    return gpim, state, th


def test_theta_items_carry_their_own_next_goal_view(nav, filled):
    cfg, gpim, state, _ = filled
    Tn, B = gpim.T, cfg.num_envs
    data = jax.tree_util.tree_map(lambda x: np.asarray(x)[: B * Tn].reshape((Tn, B) + x.shape[1:]),
                                  state.theta_buffer.data)
    np.testing.assert_array_equal(data["own_next_goal_view"][:-1], data["next_view"][1:])
    np.testing.assert_array_equal(data["own_next_goal_view"][-1], data["next_view"][-1])
    # π_θ's own views are not its goals (π_μ's): the field is not a copy of next_goal_view
    assert not np.allclose(data["own_next_goal_view"], data["next_goal_view"])
    assert "own_next_goal_view" not in state.mu_buffer.data
    assert "own_next_goal_view" not in jax.eval_shape(GPIM(_cfg(theta_hindsight=0.0), nav).init,
                                                      jax.random.PRNGKey(0)).theta_buffer.data


def test_relabelled_rows_are_on_their_goal_and_paid_the_best_skill(nav):
    cfg = _cfg(updates_per_step=0, theta_mu_share=0.25, theta_reward="l2_state")
    gpim, state, th = _filled(cfg, nav)
    assert cfg.hindsight_items == 8 and cfg.mu_share_items == 4  # of a batch of 16
    out, used = jax.jit(gpim.hindsight)(state.disc.params, th)
    out, used = jax.tree_util.tree_map(np.asarray, out), np.asarray(used)
    np.testing.assert_array_equal(used, np.arange(16) >= 8)  # the last 8 rows (nav2d: every view is a goal)
    np.testing.assert_array_equal(out["goal_view"][8:], th["next_view"][8:])
    np.testing.assert_array_equal(out["next_goal_view"][8:], th["own_next_goal_view"][8:])
    np.testing.assert_array_equal(out["goal_obs"][8:], th["next_obs"][8:])
    for k in ("obs", "action", "next_obs", "next_view", "done", "own_next_goal_view"):
        np.testing.assert_array_equal(out[k], th[k], err_msg=k)
    for k in th:
        np.testing.assert_array_equal(out[k][:8], th[k][:8], err_msg=k)
    # the skill is q_φ's most likely one for the row's next view
    logq = np.asarray(gpim.disc.log_probs(state.disc.params, gpim.disc_view(th["next_view"][8:], None)))
    np.testing.assert_array_equal(out["skill"][8:], logq.argmax(-1))
    # the l2_state baseline pays a relabelled row its best, 0; π_θ's own rows (π_μ's goals) less
    r = np.asarray(jax.jit(gpim.theta_batch)(state.disc.params, out).reward)
    np.testing.assert_array_equal(r[8:], 0.0)
    assert (r[:8] < 0).all()


def test_gpim_reward_on_a_relabelled_row_is_its_largest_over_skills(filled):
    cfg, gpim, state, th = filled
    assert cfg.num_skills == 4
    out, _ = jax.jit(gpim.hindsight)(state.disc.params, th)
    r = np.asarray(jax.jit(gpim.theta_batch)(state.disc.params, out).reward)[8:]
    per_skill = np.stack([np.asarray(gpim.theta_batch(state.disc.params, {**out, "skill": np.full(16, w, np.int32)}).reward)[8:]
                          for w in range(4)], -1)
    np.testing.assert_allclose(r, per_skill.max(-1), rtol=1e-6, atol=1e-6)
    assert (per_skill.max(-1) > per_skill.min(-1)).all()  # q_φ tells the skills apart: a real check


def test_train_call_with_hindsight_is_finite_and_relabels(nav):
    # (horizon 0's relabel is checked above through GPIM.hindsight; this runs the learn loop with it)
    cfg = _cfg(theta_mu_share=0.25, disc=DiscConfig(time_input=True), theta_hindsight_horizon=4)
    state = init_state(cfg, nav)
    state, m = make_train_call(cfg, nav)(state)
    assert all(np.isfinite(float(v)) for v in m.values()), m
    np.testing.assert_allclose(float(m["theta/hindsight_used"]), 0.5)
    assert 0.0 < float(m["theta/mu_share_used"]) <= 0.25


def test_horizon_goals_are_later_views_of_the_same_episode_held_fixed(nav):
    k = 5
    cfg = _cfg(updates_per_step=0, theta_hindsight_horizon=k)
    gpim, state, th = _filled(cfg, nav)
    Tn, B = gpim.T, cfg.num_envs
    data = jax.tree_util.tree_map(lambda x: np.asarray(x)[: B * Tn].reshape((Tn, B) + x.shape[1:]),
                                  state.theta_buffer.data)
    offsets = np.full((Tn, B), -1)
    for t in range(Tn):
        for b in range(B):
            for j in range(k):  # which later view of env b's episode it is (views differ: the agents move)
                if np.array_equal(data["own_next_goal_view"][t, b], data["next_view"][min(t + j, Tn - 1), b]):
                    offsets[t, b] = j
                    break
    assert (offsets >= 0).all()  # each is s̃_{t+1+j}'s view with j < k (clipped at T)
    assert len(np.unique(offsets[: Tn - k])) == k  # and the offsets vary (j ~ U{0..k-1})
    out, used = jax.jit(gpim.hindsight)(state.disc.params, th)
    out = jax.tree_util.tree_map(np.asarray, out)
    np.testing.assert_array_equal(out["goal_view"][8:], th["own_next_goal_view"][8:])
    np.testing.assert_array_equal(out["next_goal_view"][8:], th["own_next_goal_view"][8:])  # held fixed
    logq = np.asarray(gpim.disc.log_probs(state.disc.params, gpim.disc_view(th["own_next_goal_view"][8:], None)))
    np.testing.assert_array_equal(out["skill"][8:], logq.argmax(-1))
    for key in th:
        np.testing.assert_array_equal(out[key][:8], th[key][:8], err_msg=key)


@pytest.mark.parametrize("kw, match", [
    (dict(theta_hindsight=1.0), "theta_hindsight must be in"),
    (dict(theta_hindsight=0.5, goal_mode="final"), "theta_hindsight needs goal_mode trajectory"),
    (dict(theta_hindsight=0.01), "theta_hindsight .* rounds to 0 items"),
    (dict(theta_hindsight=0.75, theta_mu_share=0.5), "exceed π_θ's batch"),
    (dict(theta_hindsight=5 / 16, data_shards=2), "theta_hindsight .* not divisible by data_shards 2"),
    (dict(theta_hindsight_horizon=-1), "theta_hindsight_horizon must be >= 0"),
    (dict(theta_hindsight=0.0, theta_hindsight_horizon=4), "theta_hindsight_horizon needs theta_hindsight"),
])
def test_config_errors_name_the_field(kw, match):
    with pytest.raises(ConfigError, match=match):
        _cfg(**kw)
