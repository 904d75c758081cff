"""Lazy metrics: a metric as a function and the traced arrays it reads, realised where it is read.

``Lazy(fn, *args)`` is a pytree (the arrays are its leaves, ``fn`` its static part), so it passes
through ``vmap``, ``value_and_grad``'s aux and ``lax.cond``'s operands; calling it computes
``fn(*args)``. ``GPIM.learn`` with ``metrics_mode="lazy"`` realises an update's metrics inside a
``lax.cond`` branch taken once per ``metrics_every`` updates, so that their reductions run there.
"""

from __future__ import annotations

import jax


@jax.tree_util.register_pytree_node_class
class Lazy:
    def __init__(self, fn, *args):
        self.fn, self.args = fn, args

    def __call__(self):
        return self.fn(*self.args)

    def tree_flatten(self):
        return self.args, self.fn

    @classmethod
    def tree_unflatten(cls, fn, args):
        return cls(fn, *args)


class _Half:
    """``fn`` on the ``i``-th half of stacked arguments (a vmapped pair's metric, one policy's)."""

    def __init__(self, fn, i):
        self.fn, self.i = fn, i

    def __call__(self, *args):
        return self.fn(*[None if a is None else a[self.i] for a in args])

    def __eq__(self, other):
        return isinstance(other, _Half) and (self.fn, self.i) == (other.fn, other.i)

    def __hash__(self):
        return hash((self.fn, self.i))


def unstack_lazy(m: dict):
    """A vmapped pair's metrics -> the two policies' metrics; a :class:`Lazy` keeps its stacked
    arrays (no slices until it is realised), others are indexed."""
    def half(v, i):
        return Lazy(_Half(v.fn, i), *v.args) if isinstance(v, Lazy) else v[i]
    return ({k: half(v, 0) for k, v in m.items()}, {k: half(v, 1) for k, v in m.items()})


def realise(m: dict) -> dict:
    """Metrics with every :class:`Lazy` computed (arrays pass as they are)."""
    return {k: v() if isinstance(v, Lazy) else v for k, v in m.items()}
