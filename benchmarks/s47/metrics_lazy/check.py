import sys; sys.path.insert(0, "tests")
import jax, numpy as np
from conftest import tiny_config
from envs import make_env
from gpim_jax.train_step import GPIM, make_train_step
from test_learn_draws import _filled

k, U = 2, 4
import os; FUSES = os.environ.get("FUSES", "auto,off").split(","); EXTRA = dict(goal_render="state") if os.environ.get("STATEGOAL") else {}
cfg1 = tiny_config(**EXTRA, updates_per_step=U)
g1, state = _filled(cfg1)
key = jax.random.PRNGKey(7)
args = (state.mu_buffer, state.theta_buffer, state.env_steps)
mu1, th1, d1, m1 = jax.jit(g1.learn)(state.mu, state.theta, state.disc, *args, key)
for fuse in FUSES:
  for mode in ("cond", "lazy"):
    cfgk = tiny_config(**EXTRA, updates_per_step=U, metrics_every=k, metrics_mode=mode, fuse_updates=fuse)
    c1 = tiny_config(**EXTRA, updates_per_step=U, fuse_updates=fuse)
    g1b = GPIM(c1, make_env(c1.env)); gk = GPIM(cfgk, make_env(cfgk.env))
    mu1, th1, d1, m1 = jax.jit(g1b.learn)(state.mu, state.theta, state.disc, *args, key)
    muk, thk, dk, mk = jax.jit(gk.learn)(state.mu, state.theta, state.disc, *args, key)
    la = jax.tree_util.tree_leaves((mu1, th1, d1)); lb = jax.tree_util.tree_leaves((muk, thk, dk))
    exact = all(np.array_equal(a, b) for a, b in zip(la, lb))
    maxd = max(float(np.max(np.abs(np.asarray(a, np.float64) - np.asarray(b, np.float64)))) if np.size(a) else 0 for a, b in zip(la, lb))
    assert set(mk) == set(m1) and all(v.shape == (U // k,) for v in mk.values())
    mmax = max(float(np.max(np.abs(np.asarray(mk[n]) - np.asarray(m1[n])[k - 1::k]))) for n in m1)
    mex = all(np.array_equal(mk[n], np.asarray(m1[n])[k - 1::k]) for n in m1)
    print(f"fuse={fuse} fused={gk.fuse} mode={mode}: learners exact={exact} maxdiff={maxd:.2e}; metrics == k-th updates' exact={mex} maxdiff={mmax:.2e}; n_metrics={len(m1)}", flush=True)
    for a, b in zip(la, lb): np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-6)
    for n in m1: np.testing.assert_allclose(mk[n], np.asarray(m1[n])[k - 1::k], rtol=1e-6, atol=1e-6, err_msg=n)
# train step with lazy: finite metrics and same names
cfgk = tiny_config(**EXTRA, updates_per_step=U, metrics_every=k, metrics_mode="lazy")
s1, ms1 = jax.jit(make_train_step(cfg1, make_env(cfg1.env)))(state)
sk, msk = jax.jit(make_train_step(cfgk, make_env(cfgk.env)))(state)
assert set(ms1) == set(msk) and all(np.isfinite(np.asarray(v)).all() for v in msk.values())
for a, b in zip(jax.tree_util.tree_leaves(s1), jax.tree_util.tree_leaves(sk)): np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-6)
print("train_step ok")
