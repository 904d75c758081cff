"""flax.linen networks: MLP, tanh-Gaussian actor, twin critic, discriminator and goal encoders."""

from __future__ import annotations

import dataclasses
from typing import Callable, Optional, Sequence

import distrax
import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


def append_one(x):
    """``x [..., d]`` -> ``[..., d + 1]`` whose last entry is 1 (the input of :class:`FoldedDense`)."""
    return jnp.concatenate([x, jnp.ones(x.shape[:-1] + (1,), x.dtype)], axis=-1)


def fold(kernel, bias, keep_one: bool):
    """``[[kernel], [bias]]`` (``[in + 1, out]``); with ``keep_one`` one more column that copies
    the input's trailing 1 (``[in + 1, out + 1]``)."""
    w = jnp.concatenate([kernel, bias[None]], axis=0)
    if keep_one:
        one = jnp.zeros((w.shape[0], 1), w.dtype).at[-1, 0].set(1.0)
        w = jnp.concatenate([w, one], axis=1)
    return w


def dense_params(module: nn.Module, inputs: int, features: int):
    """``module``'s parameters as ``nn.Dense(features)`` declares them on ``inputs`` inputs:
    ``kernel [inputs, features]`` (LeCun normal) then ``bias [features]`` (zeros)."""
    return (module.param("kernel", nn.initializers.lecun_normal(), (inputs, features)),
            module.param("bias", nn.initializers.zeros_init(), (features,)))


class FoldedDense(nn.Module):
    """``nn.Dense(features)`` with the bias added inside the matmul: the input ends in a constant
    1 (:func:`append_one`), so x·W + b = [x, 1]·[[W], [b]], one matmul. The parameters are
    nn.Dense's (``kernel [in, out]``, ``bias [out]``, its initialisers), so a network built from
    these has nn.Dense's parameter tree and initial values. With ``keep_one`` the output ends in a
    1 as well (ReLU keeps it 1), ready for the next layer. Without this, the bias add (forward)
    and the bias gradient's reduction (backward) are each a GPU kernel of their own; with it they
    are part of the matmuls. Measured slower on an H100 all the same (``sac.fold_bias``)."""

    features: int
    keep_one: bool = True

    @nn.compact
    def __call__(self, x):
        kernel, bias = dense_params(self, x.shape[-1] - 1, self.features)
        return x @ fold(kernel, bias, self.keep_one)


class DenseParams(nn.Module):
    """The parameters of ``nn.Dense(features)`` on ``inputs`` inputs (``kernel``, ``bias``, its
    initialisers), returned for a caller that applies them itself."""

    features: int
    inputs: int

    @nn.compact
    def __call__(self):
        return dense_params(self, self.inputs, self.features)


class MLP(nn.Module):
    """ReLU MLP. ``fold_bias``: the same network (parameter tree, initial values and function)
    with every layer a :class:`FoldedDense`; with ``keep_one`` (and ``out`` None) the output keeps
    the trailing 1 of FoldedDense's input, for heads that fold their bias too."""

    hidden: Sequence[int]
    out: Optional[int] = None
    fold_bias: bool = False
    keep_one: bool = False

    @nn.compact
    def __call__(self, x):
        if not self.fold_bias:
            for h in self.hidden:
                x = nn.relu(nn.Dense(h)(x))
            if self.out is not None:
                x = nn.Dense(self.out)(x)
            return x
        x = append_one(x)
        for i, h in enumerate(self.hidden):  # named as nn.Dense's: the same parameter tree
            x = nn.relu(FoldedDense(h, name=f"Dense_{i}")(x))
        if self.out is not None:
            return FoldedDense(self.out, keep_one=False, name=f"Dense_{len(self.hidden)}")(x)
        return x if self.keep_one else x[..., :-1]


class GoalLinear(nn.Module):
    """An output that is affine in the goal features: ``features`` = state ++ goal features
    (the first ``split`` entries are the state); a ReLU trunk reads the state (and ``extra``, e.g.
    a critic's action) only, and out = W_0·h(s) + Σ_j g_j·W_j·h(s) + biases. For every state the
    output is then an affine function of g, so a goal that is an affine combination of trained
    goals gets the same combination of their outputs (e.g. the code 11 = 10 + 01 − 00)."""

    hidden: Sequence[int]
    out: int
    split: int

    @nn.compact
    def __call__(self, features, extra=None):
        state, goal = features[..., : self.split], features[..., self.split:]
        if extra is not None:
            state = jnp.concatenate([state, extra], axis=-1)
        h = MLP(self.hidden)(state)
        g = jnp.concatenate([jnp.ones(goal.shape[:-1] + (1,), goal.dtype), goal], axis=-1)
        w = nn.Dense(self.out * g.shape[-1])(h).reshape(h.shape[:-1] + (g.shape[-1], self.out))
        return jnp.einsum("...j,...jo->...o", g, w)


def attend_objects(goal, offsets, feats, A, b, mask=None):
    """Goal-conditioned attention over object slots: ``goal [..., G]``, ``offsets [..., N, D]``,
    ``feats [..., N, F]``, ``A [G, F]``, ``b [F]``, ``mask [G, F]`` (None: all ones).
    score_n = gᵀ (A ⊙ mask) f_n + bᵀ f_n, w = softmax_n(score), pooled = Σ_n w_n offset_n.
    Returns ``(pooled [..., D], w [..., N], score [..., N])``."""
    if mask is not None:
        A = A * jnp.asarray(mask, A.dtype)
    score = jnp.einsum("...g,gf,...nf->...n", goal, A, feats) + feats @ b
    w = jax.nn.softmax(score, axis=-1)
    pooled = jnp.einsum("...n,...nd->...d", w, offsets)
    return pooled, w, score


@dataclasses.dataclass(frozen=True)
class AttentionSpec:
    """How the goal-structured networks attend objects (:class:`ObjectAttention`); hashable, so
    that it can be a flax module attribute.

    ``slots = (start, count, offset_dim, feature_dim)``: ``count`` objects from ``start`` on in the
    state, each its offset from the agent then its features (e.g. colour and shape one-hots).
    ``mask`` (``[G][F]`` of 0/1, None = all ones): which goal features may match which object
    features. ``hide``: (start, stop) of the state before the object block that the MLP leaves out
    too (the env's identity-indexed entries, sac.attention_hide_identity; None: none). ``bias``: the
    goal-independent score term bᵀ f_n (False: b = 0, not a parameter). ``init_scale``: the
    standard deviation of A at init (sac.attention_init_scale). ``heads``: independent attentions
    (each its own A and b, so its own signs at init), whose pooled offsets all go into the MLP
    (sac.attention_heads); 1 keeps A's shape ``[G, F]``, more give ``[heads, G, F]``."""

    slots: tuple
    mask: Optional[tuple] = None
    hide: Optional[tuple] = None
    bias: bool = True
    init_scale: float = 1.0
    heads: int = 1


class ObjectAttention(nn.Module):
    """An output that reads the goal only through an attention over the objects of the state.

    ``features`` = state ++ goal features (the first ``split`` entries are the state). The env
    declares its object slots in the state (``spec.slots``, :class:`AttentionSpec`). The goal
    scores every object, score_n = gᵀ (A ⊙ mask) f_n + bᵀ f_n (A ~ N(0, init_scale²) at init, so
    that different one-hot skills start with different preferences; b = 0), and the
    softmax-weighted offset pooled = Σ_n w_n offset_n goes, with the state outside the object
    block (and ``extra``, e.g. a critic's action), into an MLP. The object block itself is left
    out of the trunk, so the output does not depend on the order of the objects. With
    colour↔colour and shape↔shape blocks in ``spec.mask``, the score is a sum of a colour term and
    a shape term, so a held-out colour-shape code attends the object that matches both."""

    hidden: Sequence[int]
    out: int
    split: int
    spec: AttentionSpec
    return_pooled: bool = False  # also return the pooled offset: ``(out, pooled)``

    @nn.compact
    def __call__(self, features, extra=None):
        spec = self.spec
        state, goal = features[..., : self.split], features[..., self.split:]
        start, count, od, fd = spec.slots
        end = start + count * (od + fd)
        objs = state[..., start:end].reshape(state.shape[:-1] + (count, od + fd))
        offsets, feats = objs[..., :od], objs[..., od:]
        lead = () if spec.heads == 1 else (spec.heads,)
        A = self.param("A", nn.initializers.normal(spec.init_scale), lead + (goal.shape[-1], fd))
        b = self.param("b", nn.initializers.zeros, lead + (fd,)) if spec.bias else jnp.zeros(lead + (fd,), A.dtype)
        if spec.heads == 1:
            pooled, _, _ = attend_objects(goal, offsets, feats, A, b, spec.mask)
        else:  # one pooled offset per head, side by side: [..., heads * D]
            per_head = jax.vmap(lambda a, c: attend_objects(goal, offsets, feats, a, c, spec.mask)[0], out_axes=-2)
            pooled = per_head(A, b).reshape(goal.shape[:-1] + (spec.heads * od,))
        parts = [state[..., :start], state[..., end:], pooled]
        if spec.hide is not None:
            lo, hi = spec.hide
            if not 0 <= lo <= hi <= start:
                raise ValueError(f"hide {spec.hide} must lie before the object block (start {start})")
            parts[0] = jnp.concatenate([state[..., :lo], state[..., hi:start]], axis=-1)
        if extra is not None:
            parts.append(extra)
        out = MLP(self.hidden, out=self.out)(jnp.concatenate(parts, axis=-1))
        return (out, pooled) if self.return_pooled else out


def goal_head(hidden, out, split, attention: Optional[AttentionSpec] = None):
    """The goal-structured output module of the actor and critics: :class:`ObjectAttention`
    where ``attention`` is given, else :class:`GoalLinear`."""
    if attention is not None:
        return ObjectAttention(hidden, out, split, attention)
    return GoalLinear(hidden, out, split)


class TanhGaussianActor(nn.Module):
    """π(a|features): a diagonal Gaussian squashed by tanh into [-1, 1]^A. With ``split`` (the
    state's width), its outputs are affine in the goal features (:class:`GoalLinear`)."""

    hidden: Sequence[int]
    action_size: int
    split: Optional[int] = None
    attention: Optional[AttentionSpec] = None  # with split: ObjectAttention, else GoalLinear
    # with slots: the mean gets c · (the attended object's offset), c a learnt scalar starting at
    # this value (0: none): "move toward the attended object" as the initial behaviour
    toward: float = 0.0
    fold_bias: bool = False  # plain MLP actor (no split): biases inside the matmuls (FoldedDense)

    @nn.compact
    def __call__(self, features):
        if self.split is not None and self.attention is not None and self.toward:
            out, pooled = ObjectAttention(self.hidden, 2 * self.action_size, self.split, self.attention,
                                          return_pooled=True)(features)
            c = self.param("toward", nn.initializers.constant(self.toward), ())
            mean, log_std = out[..., : self.action_size] + c * pooled, out[..., self.action_size:]
            return mean, jnp.clip(log_std, LOG_STD_MIN, LOG_STD_MAX)
        if self.split is not None:
            out = goal_head(self.hidden, 2 * self.action_size, self.split, self.attention)(features)
            mean, log_std = out[..., : self.action_size], out[..., self.action_size:]
            return mean, jnp.clip(log_std, LOG_STD_MIN, LOG_STD_MAX)
        if self.fold_bias:  # both heads as one matmul with their biases inside it
            h = MLP(self.hidden, fold_bias=True, keep_one=True)(features)
            heads = [DenseParams(self.action_size, h.shape[-1] - 1, name=f"Dense_{i}")() for i in (0, 1)]
            out = h @ jnp.concatenate([fold(k, b, keep_one=False) for k, b in heads], axis=-1)
            mean, log_std = out[..., : self.action_size], out[..., self.action_size:]
            return mean, jnp.clip(log_std, LOG_STD_MIN, LOG_STD_MAX)
        h = MLP(self.hidden)(features)
        mean = nn.Dense(self.action_size)(h)
        log_std = jnp.clip(nn.Dense(self.action_size)(h), LOG_STD_MIN, LOG_STD_MAX)
        return mean, log_std


def tanh_gaussian(mean, log_std) -> distrax.Distribution:
    base = distrax.MultivariateNormalDiag(mean, jnp.exp(log_std))
    return distrax.Transformed(base, distrax.Block(distrax.Tanh(), ndims=1))


class TwinCritic(nn.Module):
    """Two independent Q(features, action) heads; returns ``[2, batch]``."""

    hidden: Sequence[int]
    split: Optional[int] = None  # see GoalLinear
    attention: Optional[AttentionSpec] = None  # see ObjectAttention (each head its own attention)

    @nn.compact
    def __call__(self, features, action):
        if self.split is not None:
            head = lambda: goal_head(self.hidden, 1, self.split, self.attention)(features, action)[..., 0]  # noqa: E731
            return jnp.stack([head(), head()], axis=0)
        x = jnp.concatenate([features, action], axis=-1)
        q1 = MLP(self.hidden, out=1)(x)[..., 0]
        q2 = MLP(self.hidden, out=1)(x)[..., 0]
        return jnp.stack([q1, q2], axis=0)


class StackedTwinCritic(nn.Module):
    """:class:`TwinCritic` (no ``split``) with the two heads' weights stacked on a leading axis of
    2 (``params/heads/Dense_i/{kernel [2, in, out], bias [2, out]}``) and run as one ``nn.vmap``:
    each layer of both heads is one batched matmul instead of two, and each weight one optimizer
    leaf instead of two; on a GPU, where the SAC update is a chain of small kernels, that is fewer
    kernels per update. The same function as TwinCritic on :func:`stack_twin_params` of its
    parameters (``tests/test_stacked_critic.py``). Returns ``[2, batch]``."""

    hidden: Sequence[int]
    fold_bias: bool = False  # biases inside the matmuls (FoldedDense): the same parameters
    # The first layer of both heads stored and applied as one Dense twice as wide
    # (``params/first/{kernel [in, 2·h0], bias [2·h0]}``, head i in columns i·h0 …), the later
    # layers stacked as above (``heads/Dense_{i-1}``): the parameters of
    # :func:`wide_first_params`, the same function.
    wide_first: bool = False

    @nn.compact
    def __call__(self, features, action):
        x = jnp.concatenate([features, action], axis=-1)
        if self.wide_first:
            if self.fold_bias:
                raise ValueError("StackedTwinCritic: wide_first does not combine with fold_bias")
            h0 = self.hidden[0]
            h = nn.relu(nn.Dense(2 * h0, name="first")(x))  # [..., 2·h0]
            h = jnp.moveaxis(h.reshape(h.shape[:-1] + (2, h0)), -2, 0)  # [2, ..., h0]
            rest = nn.vmap(MLP, variable_axes={"params": 0}, split_rngs={"params": True}, in_axes=0,
                           out_axes=0, axis_size=2)
            return rest(tuple(self.hidden[1:]), out=1, name="heads")(h)[..., 0]
        heads = nn.vmap(MLP, variable_axes={"params": 0}, split_rngs={"params": True}, in_axes=None,
                        out_axes=0, axis_size=2)
        return heads(self.hidden, out=1, fold_bias=self.fold_bias, name="heads")(x)[..., 0]


def wide_first_params(stacked: dict, layers: int) -> dict:
    """StackedTwinCritic's parameters (``heads/Dense_0 … Dense_layers``) as its ``wide_first``
    ones: the two heads' first kernels side by side (head 0's columns first) and first biases
    concatenated, the later layers renamed ``Dense_{i-1}``."""
    heads = stacked["params"]["heads"]
    k, b = heads["Dense_0"]["kernel"], heads["Dense_0"]["bias"]
    first = {"kernel": jnp.concatenate([k[0], k[1]], axis=-1), "bias": jnp.concatenate([b[0], b[1]], axis=-1)}
    rest = {f"Dense_{i - 1}": heads[f"Dense_{i}"] for i in range(1, layers + 1)}
    return {"params": {"first": first, "heads": rest}}


def stack_twin_params(params: dict) -> dict:
    """TwinCritic's parameters (heads ``MLP_0``, ``MLP_1``) as StackedTwinCritic's: the same
    weights, head i at index i of the leading axis."""
    p = params["params"]
    return {"params": {"heads": jax.tree_util.tree_map(lambda a, b: jnp.stack([a, b]), p["MLP_0"], p["MLP_1"])}}


class CategoricalActor(nn.Module):
    """π(a|features) over discrete actions: returns the logits ``[B, A]``."""

    hidden: Sequence[int]
    num_actions: int
    split: Optional[int] = None  # see GoalLinear
    attention: Optional[AttentionSpec] = None  # see ObjectAttention

    @nn.compact
    def __call__(self, features):
        if self.split is not None:
            return goal_head(self.hidden, self.num_actions, self.split, self.attention)(features)
        return MLP(self.hidden, out=self.num_actions)(features)


class TwinDiscreteCritic(nn.Module):
    """Two Q(features, ·) heads giving a value per action: ``[2, B, A]``."""

    hidden: Sequence[int]
    num_actions: int
    split: Optional[int] = None  # see GoalLinear
    attention: Optional[AttentionSpec] = None  # see ObjectAttention (each head its own attention)

    @nn.compact
    def __call__(self, features):
        if self.split is not None:
            head = lambda: goal_head(self.hidden, self.num_actions, self.split, self.attention)(features)  # noqa: E731
            return jnp.stack([head(), head()], axis=0)
        q1 = MLP(self.hidden, out=self.num_actions)(features)
        q2 = MLP(self.hidden, out=self.num_actions)(features)
        return jnp.stack([q1, q2], axis=0)


# -- goal encoders: goal -> features ----------------------------------------------------------


class IdentityEncoder(nn.Module):
    """Flattens a vector goal and, when its bounds are known, rescales it to [-1, 1]."""

    low: Optional[Sequence[float]] = None
    high: Optional[Sequence[float]] = None

    @nn.compact
    def __call__(self, goal):
        goal = goal.astype(jnp.float32)
        if self.low is not None and self.high is not None:
            low = jnp.asarray(self.low, jnp.float32)
            high = jnp.asarray(self.high, jnp.float32)
            goal = 2.0 * (goal - low) / (high - low) - 1.0
        return goal.reshape(goal.shape[: goal.ndim - 1] + (-1,))


class PadEncoder(nn.Module):
    """``inner``'s features, zero-padded on the last axis to ``width``: gives π_μ (one-hot skill)
    and π_θ (a vector goal) networks of one shape, so that their SAC updates can run as one
    vmapped update (``GPIMConfig.fuse_updates``). Zero inputs leave the function unchanged."""

    inner: nn.Module
    width: int

    @nn.compact
    def __call__(self, goal):
        x = self.inner(goal)
        pad = self.width - x.shape[-1]
        if pad < 0:
            raise ValueError(f"PadEncoder: {x.shape[-1]} features exceed width {self.width}")
        return jnp.pad(x, [(0, 0)] * (x.ndim - 1) + [(0, pad)])


class MLPEncoder(nn.Module):
    hidden: Sequence[int]
    features: int

    @nn.compact
    def __call__(self, goal):
        x = goal.astype(jnp.float32).reshape(goal.shape[:1] + (-1,)) if goal.ndim > 1 else goal
        return MLP(self.hidden, out=self.features)(x)


def spatial_soft_argmax(feature_map: jax.Array, temperature: jax.Array) -> jax.Array:
    """Expected (x, y) in [-1, 1] of each channel's softmax over positions: ``[B, H, W, C] -> [B, 2C]``."""
    b, h, w, c = feature_map.shape
    logits = feature_map.reshape(b, h * w, c) / temperature
    p = jax.nn.softmax(logits, axis=1)  # over positions
    xs = jnp.linspace(-1.0, 1.0, w)
    ys = jnp.linspace(1.0, -1.0, h)  # image row 0 is the top: y up
    grid_x = jnp.tile(xs[None, :], (h, 1)).reshape(h * w)
    grid_y = jnp.tile(ys[:, None], (1, w)).reshape(h * w)
    ex = jnp.einsum("bpc,p->bc", p, grid_x)
    ey = jnp.einsum("bpc,p->bc", p, grid_y)
    return jnp.concatenate([ex, ey], axis=-1)


class SpatialSoftmaxEncoder(nn.Module):
    """Image goal encoder: a patch conv (kernel = stride = ``patch``) -> per-channel spatial
    soft-argmax, i.e. the image coordinates where each learned channel fires.

    The patch conv is written as reshape + Dense: the same function as ``nn.Conv`` with
    ``kernel_size = strides = patch``, several times faster on XLA:CPU.
    """

    channels: int = 16
    patch: int = 5

    @nn.compact
    def __call__(self, image):
        x = nn.Dense(self.channels)(patchify(image.astype(jnp.float32) * 2.0 - 1.0, self.patch))
        log_temp = self.param("log_temperature", nn.initializers.constant(jnp.log(0.1)), ())
        return spatial_soft_argmax(x, jnp.exp(log_temp))


def patchify(image: jax.Array, patch: int) -> jax.Array:
    """``[B, H, W, C] -> [B, H/p, W/p, p*p*C]``: the input of a conv with kernel = stride = p."""
    b, h, w, c = image.shape
    if h % patch or w % patch:
        raise ValueError(f"image {h}x{w} is not divisible into {patch}x{patch} patches")
    x = image.reshape(b, h // patch, patch, w // patch, patch, c).transpose(0, 1, 3, 2, 4, 5)
    return x.reshape(b, h // patch, w // patch, patch * patch * c)


def unpatchify(x: jax.Array, patch: int, channels: int) -> jax.Array:
    """Inverse of :func:`patchify`: ``[B, h, w, p*p*C] -> [B, h*p, w*p, C]``."""
    b, h, w, _ = x.shape
    x = x.reshape(b, h, w, patch, patch, channels).transpose(0, 1, 3, 2, 4, 5)
    return x.reshape(b, h * patch, w * patch, channels)


class ImageBody(nn.Module):
    """Image -> feature vector for the VAE encoder: a patch conv, then both the spatial
    soft-argmax keypoints (where things are) and the max over positions (what is there)."""

    channels: int = 16
    patch: int = 5

    @nn.compact
    def __call__(self, image):
        x = patchify(image.astype(jnp.float32) * 2.0 - 1.0, self.patch)
        x = nn.Dense(self.channels)(x)
        log_temp = self.param("log_temperature", nn.initializers.constant(jnp.log(0.1)), ())
        keypoints = spatial_soft_argmax(x, jnp.exp(log_temp))
        present = jnp.max(nn.relu(x), axis=(1, 2))
        return jnp.concatenate([keypoints, present], axis=-1)


class VAEGoalEncoder(nn.Module):
    """β-VAE over goals: E(z|g) = N(μ(g), diag σ²(g)), decoder D(g|z).

    ``__call__`` gives π_θ's goal features: the posterior mean μ(g) (with ``stop_gradient`` when
    ``policy_grad`` is off: the paper's *w/o Pol*). ``loss`` is Dis_loss to minimise,
    α·recon + β·KL(E(z|g) ‖ N(0, I)), with recon the squared error of D(z) for z ~ E(z|g)
    (a Gaussian log-likelihood up to constants); α = 0 is *w/o Rec*, β = 0 is *w/o KL*.
    Images are encoded by :class:`ImageBody` and decoded patch by patch.

    ``factorised`` (images): z = (z_colour, z_shape), each half from its own pathway of the
    picture re-composited on black (:func:`foreground_on_black`). z_colour reads one pixel, the
    brightest (:func:`peak_colour`: the shape's inside, at full coverage), so it does not depend on
    the shape. z_shape reads the coverage alone (one channel,
    :func:`foreground_coverage`) through :class:`ImageBody`, so it does not depend on the colour.
    An explicit structural prior (two named factors), not something the β-VAE learns; D decodes
    the whole z as usual.

    ``table`` (goals from a finite set, ``encoder.goal_table``): a function giving the env's
    ``[G, *goal_shape]`` goal table. The encoder then also takes integer goals ``[B]``, indices
    into it: E encodes the G table goals once and gathers, so ``E(table)[i] == E(table[i])``
    exactly, at a cost of G goals instead of B (colour_shape: 4 images, not a 128 batch). In
    ``loss`` each table goal's terms are weighted by its share of the batch: the same Dis_loss in
    expectation, one z sample per distinct goal. Image goals still take the image path.
    """

    goal_shape: Sequence[int]
    z_dim: int = 2
    hidden: int = 128
    alpha: float = 1.0
    beta: float = 1.0
    policy_grad: bool = True
    channels: int = 16
    patch: int = 5
    low: Optional[Sequence[float]] = None  # vector goals: bounds, rescaled to [-1, 1]
    high: Optional[Sequence[float]] = None
    loss_batch: Optional[int] = None  # Dis_loss on the first loss_batch goals only (None = all)
    foreground: bool = False  # images: read them through foreground_on_black (background-invariant)
    factorised: bool = False  # images: z = (colour half, shape half) from separate pathways (above)
    table: Optional[Callable[[], jax.Array]] = None  # finite goal sets: integer goals index it (above)

    has_loss = True

    @property
    def is_image(self) -> bool:
        return len(self.goal_shape) == 3

    def setup(self):
        if self.factorised:
            if not self.is_image or self.z_dim % 2:
                raise ValueError(f"factorised needs image goals and an even z_dim, got {self.goal_shape}, {self.z_dim}")
            half = self.z_dim // 2
            self.colour_pixel = nn.Dense(self.channels)  # reads the shape's colour
            self.colour_mlp = MLP((self.hidden,))
            self.colour_heads = (nn.Dense(half), nn.Dense(half))  # mean, log variance
            self.body = nn.Sequential([ImageBody(self.channels, self.patch), MLP((self.hidden,))])
            self.shape_heads = (nn.Dense(half), nn.Dense(half))
        elif self.is_image:
            self.body = nn.Sequential([ImageBody(self.channels, self.patch), MLP((self.hidden,))])
        else:
            self.body = MLP((self.hidden, self.hidden))
        if not self.factorised:
            self.mean_head = nn.Dense(self.z_dim)
            self.log_var_head = nn.Dense(self.z_dim)
        if self.is_image:
            gh, gw = self._grid()
            self.dec_mlp = MLP((self.hidden,), out=gh * gw * self.channels)
            self.dec_patch = nn.Dense(self.patch * self.patch * self.goal_shape[-1])
        else:
            self.dec_mlp = MLP((self.hidden, self.hidden), out=int(np.prod(self.goal_shape)))

    def _grid(self):
        return self.goal_shape[0] // self.patch, self.goal_shape[1] // self.patch

    def _prepare(self, goal):
        goal = goal.astype(jnp.float32)
        if self.is_image and (self.foreground or self.factorised):
            goal = foreground_on_black(goal)
        if not self.is_image:
            if self.low is not None and self.high is not None:
                low = jnp.asarray(self.low, jnp.float32)
                high = jnp.asarray(self.high, jnp.float32)
                goal = 2.0 * (goal - low) / (high - low) - 1.0
            goal = goal.reshape(goal.shape[:1] + (-1,))
        return goal

    def _is_index(self, goal) -> bool:
        """Integer goals ``[B]``: indices into ``table`` (static: from the dtype)."""
        if not jnp.issubdtype(goal.dtype, jnp.integer):
            return False
        if self.table is None or goal.ndim != 1:
            raise ValueError(f"integer goals {goal.shape} need a goal table (encoder.goal_table) and shape [B]")
        return True

    def encode(self, goal):
        if self._is_index(goal):
            mean, log_var = self._encode_prepared(self._prepare(self.table()))
            return mean[goal], log_var[goal]
        return self._encode_prepared(self._prepare(goal))

    def _encode_prepared(self, x):
        if self.factorised:
            hc = self.colour_mlp(self.colour_pixel(peak_colour(x)))
            hs = self.body(foreground_coverage(x)[..., None])
            mean = jnp.concatenate([self.colour_heads[0](hc), self.shape_heads[0](hs)], axis=-1)
            log_var = jnp.concatenate([self.colour_heads[1](hc), self.shape_heads[1](hs)], axis=-1)
            return mean, jnp.clip(log_var, -10.0, 5.0)
        h = self.body(x)
        return self.mean_head(h), jnp.clip(self.log_var_head(h), -10.0, 5.0)

    def decode(self, z):
        """The reconstruction, in the prepared goal space (images in [0, 1], vectors rescaled)."""
        x = self.dec_mlp(z)
        if not self.is_image:
            return x
        gh, gw = self._grid()
        x = nn.relu(x.reshape(z.shape[:1] + (gh, gw, self.channels)))
        x = self.dec_patch(x)
        return jax.nn.sigmoid(unpatchify(x, self.patch, self.goal_shape[-1]))

    def __call__(self, goal):
        mean, _ = self.encode(goal)
        if self.is_initializing():
            self.decode(mean)  # create the decoder's parameters too
        return mean if self.policy_grad else jax.lax.stop_gradient(mean)

    def loss(self, goal, key):
        """``(Dis_loss, metrics)``, averaged over the batch (its first ``loss_batch`` goals)."""
        if self.loss_batch is not None:
            goal = goal[: self.loss_batch]
        index = self._is_index(goal)
        target = self._prepare(self.table() if index else goal)  # E's input and D's target
        mean, log_var = self._encode_prepared(target)
        z = mean + jnp.exp(0.5 * log_var) * jax.random.normal(key, mean.shape)
        recon = self.decode(z)
        rec = jnp.sum((recon - target).reshape(target.shape[0], -1) ** 2, axis=-1)
        kl = gaussian_kl(mean, log_var)
        if index:  # the table's goals, each weighted by its share of the batch
            weight = jnp.mean(jax.nn.one_hot(goal, target.shape[0], dtype=jnp.float32), axis=0)
            rec, kl = jnp.sum(weight * rec), jnp.sum(weight * kl)
        else:
            rec, kl = rec.mean(), kl.mean()
        loss = self.alpha * rec + self.beta * kl
        return loss, {"vae_recon": rec, "vae_kl": kl}


def foreground_on_black(image: jax.Array) -> jax.Array:
    """``[B, H, W, C]`` images of one plain-coloured shape composited on a plain background,
    ``x = bg + m·(fg − bg)`` with coverage ``m ∈ [0, 1]``, re-composited on black: ``m·fg``.

    The background is the corner pixel; ``m`` is each pixel's largest channel distance from it,
    divided by the image's largest (the shape's inside, ``m ≈ 1``), and ``fg`` is the colour of
    that most distant pixel. The result does not depend on the background's colour (exactly so
    for images of that form), an explicit invariance for goals whose background changes.
    """
    b, h, w, c = image.shape
    dist = jnp.max(jnp.abs(image - image[:, :1, :1, :]), axis=-1).reshape(b, h * w)
    peak = jnp.argmax(dist, axis=-1)
    fg = jnp.take_along_axis(image.reshape(b, h * w, c), peak[:, None, None], axis=1)  # [B, 1, C]
    coverage = dist / jnp.maximum(jnp.take_along_axis(dist, peak[:, None], axis=1), 1e-6)
    return (coverage[..., None] * fg).reshape(b, h, w, c)


def peak_colour(image: jax.Array) -> jax.Array:
    """``[B, H, W, C]`` pictures on black -> ``[B, C]``: the colour of each picture's pixel with the
    largest channel (for ``m·fg``, a pixel at full coverage m = 1, whose colour is fg)."""
    b, h, w, c = image.shape
    flat = image.reshape(b, h * w, c)
    peak = jnp.argmax(jnp.max(flat, axis=-1), axis=-1)
    return jnp.take_along_axis(flat, peak[:, None, None], axis=1)[:, 0]


def foreground_coverage(image: jax.Array) -> jax.Array:
    """``[B, H, W, C]`` pictures on black, ``m·fg`` (:func:`foreground_on_black`) -> ``[B, H, W]``
    coverage m: each pixel's largest channel over the image's largest, so it does not depend on
    the shape's colour."""
    peak = jnp.max(image, axis=-1)
    return peak / jnp.maximum(jnp.max(peak, axis=(1, 2), keepdims=True), 1e-6)


def gaussian_kl(mean, log_var):
    """KL(N(mean, exp(log_var)) ‖ N(0, I)) per sample, summed over the latent dims."""
    return 0.5 * jnp.sum(jnp.exp(log_var) + mean**2 - 1.0 - log_var, axis=-1)


class Discriminator(nn.Module):
    """q_φ(ω|view): logits over K skills."""

    hidden: Sequence[int]
    num_skills: int
    fold_bias: bool = False  # biases inside the matmuls (FoldedDense): the same parameters

    @nn.compact
    def __call__(self, view):
        return MLP(self.hidden, out=self.num_skills, fold_bias=self.fold_bias)(view)


class GaussianMixtureDensity(nn.Module):
    """q_ν(x): a mixture of ``components`` diagonal Gaussians over ``[..., d]`` inputs in
    [-1, 1]^d (means drawn uniformly there, std 0.5 at init, never below ``min_std``); returns
    log q_ν(x) ``[...]``. The density model of the state-marginal bonus (``DiscConfig.density_lambda``)."""

    components: int
    min_std: float

    @nn.compact
    def __call__(self, x):
        d = x.shape[-1]
        logits = self.param("logits", nn.initializers.zeros, (self.components,))
        means = self.param("means", nn.initializers.uniform(2.0), (self.components, d))
        raw_std = self.param("raw_std", nn.initializers.constant(0.5), (self.components, d))
        std = self.min_std + nn.softplus(raw_std)
        mixture = distrax.MixtureSameFamily(
            mixture_distribution=distrax.Categorical(logits=logits),
            components_distribution=distrax.MultivariateNormalDiag(means - 1.0, std),
        )
        return mixture.log_prob(x)
