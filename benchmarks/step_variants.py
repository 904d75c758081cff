"""Issue 5: where the GPIM train call's time goes, as paired variants in ONE process.

``python -m benchmarks.step_variants --parts rollout,update --envs 128,2048 --out X.json``

* ``rollout``: the lockstep rollout alone (Step I, render, Step II: T + 1 batched env steps of
  2·N envs), jitted, one warm-up call and ``--repeats`` timed calls, for each layout of
  ``ROLLOUTS``. ``head`` is ``GPIM.rollout_lockstep`` (since session 23 a ``[2, B]`` nested vmap
  of env.step over (s_μ, s̃); until then it was ``interleaved``; ``flat`` is it with
  ``lockstep_layout="flat"``); the others compute the same trajectories
  (``tests/test_step_variants.py`` checks that they agree) with another layout of the 2·N env
  states, except ``probe_nowhere``, which drops the freeze of π_θ's envs at i = 0 (a cost probe,
  not a correct rollout).
Every row uses ``benchmarks.gpu``'s GPIM config (``--goal-render``: state goals by default; until
session 23's review it was the env's default render, for halfcheetah 50×50×3 images).

* ``update``: the whole train call (one train step, UTD 0.5 per policy by default) for each entry of
  ``--update-variants``: ``default``, ``unroll<k>`` (``update_unroll = k``), ``autotune0`` (the
  train call compiled with ``xla_gpu_autotune_level = 0``), or ``updates<n>`` (``updates_per_step
  = n``, e.g. to split the call into rollout and update time), ``flat`` (``lockstep_layout="flat"``),
``twin`` (``sac.stacked_critic = False``: the twin critic as two networks, the layout before session 40),
``parallel`` (``sac.parallel_update`` and ``parallel_disc``: the update's steps independent of
each other), ``seq`` (neither: the sequential order), ``psac`` (``sac.parallel_update`` only),
``cmdopts`` (the GPU flags of ``gpim_jax.xla_flags`` given to this compile as its
options instead of through ``XLA_FLAGS``), ``lt`` / ``notriton`` (the compile options
``xla_gpu_enable_cublaslt`` on / ``xla_gpu_enable_triton_gemm`` off), ``fold`` (``sac.fold_bias``
and ``disc.fold_bias``), ``wfirst`` (``sac.wide_first``), ``metrics<k>`` (``metrics_every = k``;
``wide``, ``fcarry`` and ``frows``, options measured slower in sessions 43–44, are removed: run
them at commit 8ff7346); parts join with ``+``
(``parallel+unroll2``). A row that fails records its error and the others still run. Each
row's ``hlo`` counts its compiled HLO's GEMM calls (Triton fusions, cuBLASLt, cuBLAS) and the
update loop's kernels and depth; ``--hlo-dir`` keeps the HLO.

XLA flags that must be set for the whole process (e.g. command buffers) go in ``XLA_FLAGS`` of a
second process; every row records the ``XLA_FLAGS`` it ran under.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import time

import jax
import jax.numpy as jnp
import numpy as np

from benchmarks.hlo_census import update_loop_trips
from gpim_jax.rollout import Trajectory
from gpim_jax.train_step import GPIM, deinterleave, interleave, unstack
from gpim_jax.xla_flags import GPU_FLAGS


# -- rollout layouts ---------------------------------------------------------------------------
def rollout_head(g: GPIM, mu_params, skill, theta_params, key):
    return g.rollout_lockstep(mu_params, skill, theta_params, key)


def _reset_both(g: GPIM, key, B):
    k_mu, k_theta, k_roll = jax.random.split(key, 3)
    keys = interleave(jax.random.split(k_mu, B), jax.random.split(k_theta, B))
    s_all = jax.vmap(g.env.reset)(keys)  # the same initial states as head
    return s_all, k_roll


def _finish(g, mu_traj, theta_traj, goal_views):
    T = g.T
    mu_traj = jax.tree_util.tree_map(lambda x: x[:T], mu_traj)
    theta_traj = jax.tree_util.tree_map(lambda x: x[1:], theta_traj)
    return mu_traj, theta_traj, goal_views[1:]


def rollout_interleaved(g: GPIM, mu_params, skill, theta_params, key):
    """Sessions 9–22's layout: the 2·B states interleaved in the carry as one ``[2B]`` batch
    (env b's two states side by side), one flat vmap of env.step, and a per-env ``where`` that
    freezes π_θ's envs at i = 0."""
    B, T = skill.shape[0], g.T
    s_all, k_roll = _reset_both(g, key, B)
    mu_pi = g.mu_policy(mu_params, skill)
    step_all = jax.vmap(g.env.step)
    view = jax.vmap(g.env.goal_view)
    is_mu = jnp.arange(2 * B) % 2 == 0

    def step(s_all, xs):
        i, k = xs
        k_mu_a, k_theta_a = jax.random.split(k)
        obs_mu, obs_theta = deinterleave(s_all.obs)
        goal_view = deinterleave(view(s_all))[0]
        a_mu = mu_pi(obs_mu, i, k_mu_a)
        a_theta = g.theta_act(theta_params, goal_view, obs_theta, k_theta_a)
        action = interleave(a_mu, a_theta)
        n_all = step_all(s_all, action)
        keep = is_mu | (i > 0)
        n_all = jax.tree_util.tree_map(
            lambda new, old: jnp.where(keep.reshape((-1,) + (1,) * (new.ndim - 1)), new, old), n_all, s_all)
        traj = Trajectory(obs=s_all.obs, action=action, next_obs=n_all.obs, next_view=view(n_all), done=n_all.done)
        mu_t, theta_t = unstack(jax.tree_util.tree_map(lambda x: jnp.stack(deinterleave(x)), traj))
        return n_all, (mu_t, theta_t, goal_view)

    xs = (jnp.arange(T + 1, dtype=jnp.int32), jax.random.split(k_roll, T + 1))
    _, outs = jax.lax.scan(step, s_all, xs)
    return _finish(g, *outs)


def _policy_axis_rollout(g: GPIM, mu_params, skill, theta_params, key, freeze: str):
    """Carry the 2·B states as ``[B, 2, ...]`` (env b's two states side by side, policy axis
    second: the same memory as head's interleaved ``[2B]``), step them as one flat vmap over the
    free reshape to ``[2B]``; π_θ's freeze at i = 0 as ``freeze``: ``mask`` (a ``where`` with a
    ``[1, 2]`` mask), ``dus`` (only π_θ's column rewritten), ``none`` (probe: no freeze)."""
    B, T = skill.shape[0], g.T
    s_all, k_roll = _reset_both(g, key, B)
    pairs = jax.tree_util.tree_map(lambda x: x.reshape((B, 2) + x.shape[1:]), s_all)
    mu_pi = g.mu_policy(mu_params, skill)
    step_all = jax.vmap(g.env.step)
    view2 = jax.vmap(jax.vmap(g.env.goal_view))
    flat = lambda t: jax.tree_util.tree_map(lambda x: x.reshape((2 * B,) + x.shape[2:]), t)  # noqa: E731
    pair = lambda t: jax.tree_util.tree_map(lambda x: x.reshape((B, 2) + x.shape[1:]), t)  # noqa: E731

    def step(s, xs):
        i, k = xs
        k_mu_a, k_theta_a = jax.random.split(k)
        views = view2(s)
        goal_view = views[:, 0]
        a_mu = mu_pi(s.obs[:, 0], i, k_mu_a)
        a_theta = g.theta_act(theta_params, goal_view, s.obs[:, 1], k_theta_a)
        action = jnp.stack([a_mu, a_theta], 1)
        n = pair(step_all(flat(s), flat(action)))
        if freeze == "mask":
            keep = jnp.stack([jnp.asarray(True), i > 0])
            n = jax.tree_util.tree_map(
                lambda new, old: jnp.where(keep.reshape((1, 2) + (1,) * (new.ndim - 2)), new, old), n, s)
        elif freeze == "dus":
            n = jax.tree_util.tree_map(lambda new, old: new.at[:, 1].set(jnp.where(i > 0, new[:, 1], old[:, 1])), n, s)
        traj = Trajectory(obs=s.obs, action=action, next_obs=n.obs, next_view=view2(n), done=n.done)
        mu_t = jax.tree_util.tree_map(lambda x: x[:, 0], traj)
        theta_t = jax.tree_util.tree_map(lambda x: x[:, 1], traj)
        return n, (mu_t, theta_t, goal_view)

    xs = (jnp.arange(T + 1, dtype=jnp.int32), jax.random.split(k_roll, T + 1))
    _, outs = jax.lax.scan(step, pairs, xs)
    return _finish(g, *outs)


def rollout_flat(g: GPIM, mu_params, skill, theta_params, key):
    """head with ``lockstep_layout="flat"``: the ``[2, B]`` stack reshaped to one ``[2B]`` vmap."""
    import dataclasses

    flat = GPIM(dataclasses.replace(g.config, lockstep_layout="flat"), g.env)
    return flat.rollout_lockstep(mu_params, skill, theta_params, key)


def rollout_pairs_mask(g, *a):
    return _policy_axis_rollout(g, *a, freeze="mask")


def rollout_pairs_dus(g, *a):
    return _policy_axis_rollout(g, *a, freeze="dus")


def rollout_probe_nowhere(g, *a):
    return _policy_axis_rollout(g, *a, freeze="none")


ROLLOUTS = {
    "head": rollout_head,
    "flat": rollout_flat,
    "interleaved": rollout_interleaved,
    "pairs_mask": rollout_pairs_mask,
    "pairs_dus": rollout_pairs_dus,
    "probe_nowhere": rollout_probe_nowhere,
}


# -- measurements ------------------------------------------------------------------------------
def _now():
    return time.perf_counter()


def make_gpim(n: int, overrides: dict | None = None, small: bool = False, goal_render: str = "state"):
    """The GPIM train config of ``benchmarks.gpu``'s ``gpim_<goal_render>`` row at N envs per
    policy (its Settings: batch 512, hidden 256×2, UTD 0.5 per policy, 1M buffer; ``small``: its
    CPU version), plus ``overrides``."""
    from benchmarks.gpu import Settings, _gpim_env, _int_exact, gpim_config, resolved_backend
    from gpim_jax.config import with_overrides

    s = Settings(**Settings.small_defaults()) if small else Settings()
    env = _gpim_env(s.gpim_env, resolved_backend(s), s.gpim_env_kwargs)
    T = env.episode_length
    updates = _int_exact(s.utd * n * T, f"updates_per_step = utd·N·T = {s.utd}·{n}·{T}")
    config = gpim_config(s, n, goal_render, updates)
    if overrides:
        config = with_overrides(config, overrides)
    return GPIM(config, env), config, env


def measure_rollout(name: str, n: int, repeats: int, small: bool = False, goal_render: str = "state") -> dict:
    g, config, env = make_gpim(n, small=small, goal_render=goal_render)
    state = jax.jit(g.init)(jax.random.PRNGKey(0))
    skill = jax.random.randint(jax.random.PRNGKey(1), (n,), 0, config.num_skills)
    fn = jax.jit(lambda mp, tp, k: ROLLOUTS[name](g, mp, skill, tp, k))
    key = jax.random.PRNGKey(2)
    t = _now()
    lowered = fn.lower(state.mu.params, state.theta.params, key)
    lower_s = _now() - t
    t = _now()
    compiled = lowered.compile()
    compile_s = _now() - t
    jax.block_until_ready(compiled(state.mu.params, state.theta.params, key))
    times = []
    for i in range(repeats):
        t = _now()
        out = jax.block_until_ready(compiled(state.mu.params, state.theta.params, jax.random.fold_in(key, i)))
        times.append(_now() - t)
    steps = 2 * n * g.T
    return {"part": "rollout", "variant": name, "n": n, "goal_render": goal_render, "lower_s": lower_s, "compile_s": compile_s,
            "call_s": times, "mean_call_s": float(np.mean(times)), "env_steps_per_s": steps / float(np.mean(times)),
            "finite": bool(np.isfinite(np.asarray(out[1].next_obs)).all())}


VARIANT_PART = r"default|autotune0|cmdopts|lt|notriton|fold|wfirst|flat|twin|parallel|seq|psac|unroll[1-9][0-9]*|updates[0-9]+|metrics[1-9][0-9]*"


def compile_options(flags) -> dict:
    """``--xla_name=value`` flags as a compile's options ``{"xla_name": "value"}``."""
    return dict(f.lstrip("-").split("=", 1) for f in flags)


def variant_settings(variant: str) -> tuple[dict, dict | None]:
    """``(config overrides, compile options or None)`` of an update variant."""
    overrides, options = {}, None
    for part in variant.split("+"):  # e.g. "parallel+unroll2": each part's settings together
        if part.startswith("unroll"):
            overrides["update_unroll"] = int(part[len("unroll"):])
        elif part.startswith("updates"):
            overrides["updates_per_step"] = int(part[len("updates"):])
        elif part.startswith("metrics"):  # metrics_every: the loop's metrics read once per k updates
            overrides["metrics_every"] = int(part[len("metrics"):])
        elif part == "autotune0":
            options = {**(options or {}), "xla_gpu_autotune_level": 0}
        elif part == "cmdopts":  # the GPU flags as this compile's options, not XLA_FLAGS
            options = {**(options or {}), **compile_options(GPU_FLAGS)}
        elif part == "lt":  # cuBLASLt for the GEMMs XLA gives to cuBLAS (bias / ReLU epilogues)
            options = {**(options or {}), "xla_gpu_enable_cublaslt": True}
        elif part == "notriton":  # no Triton GEMM fusions: every GEMM to cuBLAS
            options = {**(options or {}), "xla_gpu_enable_triton_gemm": False}
        elif part == "fold":  # biases inside the matmuls (networks.FoldedDense), SAC and q_φ
            overrides["sac"] = {**overrides.get("sac", {}), "fold_bias": True}
            overrides["disc"] = {**overrides.get("disc", {}), "fold_bias": True}
        elif part == "wfirst":  # the stacked critic's first layer as one Dense over both heads
            overrides["sac"] = {**overrides.get("sac", {}), "wide_first": True}
        elif part == "flat":
            overrides["lockstep_layout"] = "flat"
        elif part == "twin":
            overrides["sac"] = {**overrides.get("sac", {}), "stacked_critic": False}
        elif part == "parallel":  # brax's SAC order and π_θ rewarded by q_φ before its step
            overrides.update(parallel_disc=True, sac={**overrides.get("sac", {}), "parallel_update": True})
        elif part == "seq":  # the sequential order (the default before session 41)
            overrides.update(parallel_disc=False, sac={**overrides.get("sac", {}), "parallel_update": False})
        elif part == "psac":  # brax's SAC order only
            overrides["sac"] = {**overrides.get("sac", {}), "parallel_update": True}
        elif part != "default":
            raise SystemExit(f"unknown update variant {variant!r}")
    return overrides, options


def hlo_stats(text: str, updates: int) -> dict:  # updates: the update loop's trips
    """What the compiled train call runs as GEMMs (so a compile option can be seen to have acted)
    and its update loop's kernels per trip and dependent-chain depth (``benchmarks.hlo_census``)."""
    from benchmarks.hlo_census import summarise

    loop = summarise(text, update_trips=updates).get("update_loop") or {}
    return {"cublas_lt_calls": text.count('custom_call_target="__cublas$lt$matmul"'),
            "cublas_calls": text.count('custom_call_target="__cublas$gemm"'),
            "triton_gemm_fusions": text.count('"kind":"__triton_gemm"') + text.count('"kind":"__triton_nested_gemm_fusion"'),
            "update_loop_ops": loop.get("ops"), "update_loop_depth": loop.get("depth")}


def measure_update(variant: str, n: int, calls: int, small: bool = False, goal_render: str = "state",
                   hlo_dir: str | None = None) -> dict:
    from gpim_jax.train_step import init_state, make_train_call

    overrides, options = variant_settings(variant)
    g, config, env = make_gpim(n, overrides=overrides, small=small, goal_render=goal_render)
    state = init_state(config, env)
    call = make_train_call(config, env, num_steps=1)
    t = _now()
    lowered = call.lower(state)
    lower_s = _now() - t
    t = _now()
    compiled = lowered.compile(options) if options else lowered.compile()
    compile_s = _now() - t
    text = compiled.as_text()
    stats = hlo_stats(text, update_loop_trips(config))
    if hlo_dir:  # the optimized HLO, for python -m benchmarks.hlo_census --hlo-in
        import gzip

        os.makedirs(hlo_dir, exist_ok=True)
        with gzip.open(os.path.join(hlo_dir, f"hlo_{variant.replace('+', '_')}_{n}.txt.gz"), "wt") as f:
            f.write(text)
    times = []
    for _ in range(calls):
        t = _now()
        state, m = compiled(state)
        jax.block_until_ready((state, m))
        times.append(_now() - t)
    steady = float(np.mean(times[1:])) if len(times) > 1 else times[0]
    per_call = config.env_steps_per_train_step(g.T)
    return {"part": "update", "variant": variant, "n": n, "goal_render": goal_render, "updates_per_step": config.updates_per_step,
            "lower_s": lower_s, "compile_s": compile_s, "compile_total_s": lower_s + compile_s,
            "call_s": times, "steady_call_s": steady, "env_steps_per_s": per_call / steady,
            "finite": bool(all(np.isfinite(np.asarray(v)).all() for v in m.values())), "hlo": stats}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--parts", default="rollout,update")
    p.add_argument("--envs", default="128,2048", help="N of the rollout rows")
    p.add_argument("--update-envs", default="1024", help="N of the update rows")
    p.add_argument("--rollouts", default=",".join(ROLLOUTS))
    p.add_argument("--update-variants", default="default,unroll2,autotune0")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--calls", type=int, default=2)
    p.add_argument("--goal-render", default="state", choices=("state", "image"),
                   help="goal type of every row (benchmarks.gpu's gpim_state / gpim_image config)")
    p.add_argument("--small", action="store_true", help="tiny networks and updates (CPU check)")
    p.add_argument("--out", default="step_variants.json")
    p.add_argument("--hlo-dir", default=None, help="write each update row's optimized HLO (gzip) here: hlo_<variant>_<N>.txt.gz, '+' as '_'")
    a = p.parse_args(argv)
    parts = a.parts.split(",")
    for r in a.rollouts.split(","):
        if r not in ROLLOUTS:
            p.error(f"unknown rollout variant {r!r}; known: {', '.join(ROLLOUTS)}")
    for v in a.update_variants.split(","):
        if not all(re.fullmatch(VARIANT_PART, part) for part in v.split("+")):
            p.error(f"unknown update variant {v!r}; known (joined by +): default, autotune0, cmdopts, lt, notriton, "
                    "fold, wfirst, flat, twin, parallel, seq, psac, unroll<k>, updates<n>, metrics<k>")
    rows = []
    meta = {"device": str(jax.devices()[0]), "device_kind": jax.devices()[0].device_kind,
            "jax": jax.__version__, "XLA_FLAGS": os.environ.get("XLA_FLAGS", "")}

    def save():
        with open(a.out, "w") as f:
            json.dump({"meta": meta, "rows": rows}, f, indent=1)

    plan = []  # (part, N, variant, measure)
    if "rollout" in parts:
        plan += [("rollout", int(n), r, lambda r, n: measure_rollout(r, n, a.repeats, a.small, a.goal_render))
                 for n in a.envs.split(",") for r in a.rollouts.split(",")]
    if "update" in parts:
        plan += [("update", int(n), v, lambda v, n: measure_update(v, n, a.calls, a.small, a.goal_render, a.hlo_dir))
                 for n in a.update_envs.split(",") for v in a.update_variants.split(",")]
    for part, n, variant, measure in plan:
        try:
            row = measure(variant, n)
        except Exception as e:  # noqa: BLE001 - the error is the row; the other rows still run
            row = {"part": part, "variant": variant, "n": n, "error": f"{type(e).__name__}: {e}"[:2000]}
            rows.append(row)
            print(f"{part:7s} N={n:5d} {variant:14s} failed: {row['error'][:300]}", flush=True)
            save()
            continue
        rows.append(row)
        call_s = row.get("mean_call_s", row.get("steady_call_s"))
        print(f"{part:7s} N={n:5d} {variant:14s} {call_s:.4f} s  {row['env_steps_per_s']:9.0f} steps/s  "
              f"compile {row['lower_s']:.1f}+{row['compile_s']:.1f} s  calls {row['call_s']}"
              + (f"  hlo {row['hlo']}" if "hlo" in row else ""), flush=True)
        save()
    return rows


if __name__ == "__main__":
    main()
