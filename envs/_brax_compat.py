"""Compatibility shims for brax 0.14 on newer jax, applied by :func:`apply` (idempotent).

``brax/fluid.py`` (used by the swimmer, whose MJCF sets a fluid viscosity) calls
``jp.clip(x, a_min=1e-12)``; jax >= 0.10 removed ``clip``'s ``a_min`` / ``a_max`` keywords, so
every swimmer step raised ``TypeError``. We do not edit site-packages: :func:`apply` replaces the
``jp`` name *inside* ``brax.fluid`` by a thin proxy of ``jax.numpy`` whose ``clip`` also accepts
the old keywords. Nothing else in brax or jax is touched.
"""

from __future__ import annotations

import jax.numpy as jnp


class _JnpWithLegacyClip:
    """``jax.numpy`` with a ``clip`` that accepts ``a_min`` / ``a_max`` as aliases of ``min`` / ``max``."""

    def __getattr__(self, name):
        return getattr(jnp, name)

    @staticmethod
    def clip(x, min=None, max=None, *, a_min=None, a_max=None, **kw):  # noqa: A002 - jnp's names
        lo = a_min if min is None else min
        hi = a_max if max is None else max
        return jnp.clip(x, lo, hi, **kw)


LEGACY_JNP = _JnpWithLegacyClip()


def clip_needs_shim() -> bool:
    """Whether this jax's ``jnp.clip`` rejects the ``a_min`` keyword brax.fluid passes."""
    try:
        jnp.clip(jnp.ones(()), a_min=0.0)
    except TypeError:
        return True
    return False


def apply() -> None:
    """Patch ``brax.fluid``'s ``jp`` where this jax needs it (safe to call many times)."""
    import brax.fluid as fluid

    if clip_needs_shim() and not isinstance(fluid.jp, _JnpWithLegacyClip):
        fluid.jp = LEGACY_JNP
