"""Frozen configuration dataclasses and per-environment presets.

Defaults follow the paper's Table 2 for 2D navigation (batch 256, discount 0.99, smoothing 0.05,
temperature 0.2, learning rate 1e-3, hidden 128, path length 20). Every value is checked in
``__post_init__`` so that bad input fails with one line before anything compiles.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Literal, Optional


class ConfigError(ValueError):
    """A bad configuration value (raised before any compilation)."""


def _check(cond: bool, msg: str) -> None:
    if not cond:
        raise ConfigError(msg)


def json_object(text: str, name: str) -> dict:
    """``text`` parsed as a JSON object, or a one-line :class:`ConfigError` naming ``name``."""
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as e:
        raise ConfigError(f"{name} must be a JSON object, got {text!r} ({e.msg})") from None
    _check(isinstance(obj, dict), f"{name} must be a JSON object, got {text!r}")
    return obj


@dataclasses.dataclass(frozen=True)
class SACConfig:
    hidden: int = 128
    layers: int = 2
    lr: float = 1e-3
    discount: float = 0.99
    tau: float = 0.05  # Polyak smoothing coefficient
    alpha: float = 0.2  # entropy temperature (initial value when learned)
    learn_alpha: bool = False
    target_entropy: Optional[float] = None  # default: -action_size
    batch_size: int = 256
    # Actor and critics affine in the goal features (networks.GoalLinear): a state-only trunk
    # and one output head per goal feature, mixed by the goal's values. For π_μ (one-hot ω) that is
    # one head per skill; for π_θ a goal that is an affine combination of trained goals (a held-out
    # code such as 11 = 10 + 01 − 00) gets the same combination of their outputs.
    goal_linear: bool = False
    # The twin critic's two heads as one stacked network (networks.StackedTwinCritic: weights
    # [2, ...], one batched matmul per layer for both heads) instead of two (TwinCritic). The same
    # initial weights and function, fewer and larger kernels on a GPU; applies to plain MLP heads
    # only (not goal_linear / object_attention, which keep TwinCritic). False: the layout of
    # checkpoints written before session 40 (a saved config without this field reads as False).
    stacked_critic: bool = True
    # Plain MLP actor and stacked critic with each layer's bias added inside its matmul
    # (networks.FoldedDense: [x, 1]·[[W], [b]]): the same parameters (names, shapes, initial
    # values) and function. Meant to save the bias-add and bias-gradient kernels on a GPU; measured
    # slower there (one H100, N = 1024 train call +8.8%, session 43: XLA put slice kernels where the
    # bias adds were, and the GEMMs are 257 wide), so off.
    fold_bias: bool = False
    # The stacked critic's first layer stored and applied as one Dense over both heads
    # (networks.wide_first_params: kernel [in, 2·hidden]), the later layers stacked as before: the
    # same function and initial weights. On a GPU it takes the layout changes of the first kernel's
    # Adam moments (two transposes, two copies per update) off the update loop: 99 kernels per
    # update instead of 103, train call 4.994 s against 5.043 s (session 44, one H200, N = 1024,
    # benchmarks/s44/wfirst.sh). Applies where the stacked critic does, without fold_bias (which
    # keeps the stacked parameters).
    wide_first: bool = True
    # Object-attention networks (networks.ObjectAttention; envs that declare ``object_slots``):
    # the goal features enter the actor and critics only through a softmax attention over the
    # objects of the state, score_n = gᵀ (A ⊙ mask) f_n + bᵀ f_n on each object's features f_n
    # (colour, shape), and the attended object's offset goes into a state MLP. With the env's
    # block mask (goal colour ↔ object colour, goal shape ↔ object shape) the score is a colour
    # term plus a shape term, learnt from different goals, so a held-out combination attends the
    # object matching both. For π_μ each one-hot skill gets its own object preference.
    object_attention: bool = False
    # With object_attention and continuous actions as wide as the object offsets (colour_shape):
    # the actor's mean gets c · (the attended object's offset), c a learnt scalar starting here
    # (0: off). Every skill then starts by moving toward the object it prefers, instead of all
    # skills starting as the same random walk (measured without it: q_φ at chance for ~0.8M steps).
    attention_toward: float = 0.0
    # object_attention for π_θ only; π_μ keeps the plain or goal_linear networks (its goal is the
    # one-hot skill, for which goal_linear's one head per skill forms skills faster than attention:
    # session 8). attention_toward then applies to π_θ's actor.
    theta_object_attention: bool = False
    # Object-attention networks leave the env's ``identity_slots`` (observation entries indexed by
    # object identity, e.g. colour_shape's per-combination present flags and offsets) out of their
    # state MLP, so the goal reaches the output only through the attention. With them in, the MLP can
    # tell goals apart by how the pooled offset matches the identity-indexed ones, whatever object
    # the attention weights: measured on colour_shape's held-out image seed 4 (session 22), π_θ's
    # actor attended the red square for every goal and still reached the trained goals, and the
    # held-out blue circle, which only the attention composes, at 0.06. With the flag on, the
    # attention of seeds 4 and 5 collapsed to one object for every goal instead (session 22,
    # experiments/results/colour_shape/README.md), so it stays off by default.
    attention_hide_identity: bool = False
    # The object-attention score's goal-independent term bᵀ f_n (a learnt preference for some object
    # features whatever the goal). False: b = 0, so the object attended depends on the goal alone.
    # In colour_shape's failing held-out code seed 5 (session 20) b preferred squares by ~3.4 for
    # every goal, more than the goal's own shape term (~2.4): the held-out red circle got the square.
    # Measured off on that seed (session 23, same π_μ): the shape term stays near 0 and all goals /
    # held out fall from 0.76 / 0.34 to 0.58 / 0.16, so it stays on by default. Together with
    # attention_hide_identity (``--variant heldout_code_attend``) held-out code seeds 5 / 2 / 1 give
    # 0.96 / 0.96 / 0.18 (were 0.34 / 0.60 / 0.06); over seeds 0-6 0.64 (session 24), and 0.85 with
    # attention_init_scale 0.1 and attention_toward 0 as well (``--variant heldout_code_attend_uniform``;
    # 0.78 over seeds 0-8).
    attention_bias: bool = True
    # The standard deviation of the attention's A at init (A ~ N(0, s²)). With ±1 goal codes and
    # colour / shape mask blocks, the sign of one scalar per factor (A's diagonal minus its
    # off-diagonal) decides at init whether a goal prefers its own colour (shape) or the other one;
    # with s = 1 that preference starts at a softmax gap of ~2 and the networks of some seeds never
    # undo a wrong sign (colour_shape held-out code seed 0, session 24: π_θ's actor and critic
    # kept the colour-flipped attention they started with). A small s starts every goal's
    # attention near uniform, so the data, not the init, choose the sign. Measured (session 24,
    # held-out code seeds 0-5): s = 0.1 alone fixes seed 0 (0.28 -> 0.96) but seeds 1 and 4 still
    # learn a flipped sign while attention_toward makes π_θ follow its early attention; with
    # toward 0 as well, seeds 0-8 give 0.98 / 0.96 / 0.98 / 0.16 / 0.96 / 0.96 / 0.98 / 0.04 / 0.98.
    attention_init_scale: float = 1.0
    # Independent attention heads in each object-attention network (each its own A and b, its
    # pooled offset one more input of the MLP). The failing held-out code seeds of
    # attention_init_scale 0.1 (session 24, seeds 3 and 7) are one attention that kept a wrong
    # colour / shape sign (or stayed uniform) in the actor and both critics alike, its softmax then
    # saturated; with several heads, each starting with its own signs through the MLP's random
    # weights, the MLP can read the head whose pooled offset tracks the reward. Measured (session
    # 27, colour_shape --variant heldout_code_attend_heads, 4 heads): held-out code seeds 0-8
    # give 0.98 / 0.96 / 0.96 / 0.96 / 0.96 / 1.00 / 0.98 / 1.00 / 1.00 (seeds 3 and 7: 0.16 / 0.04
    # with one head); every trained network keeps at least one diagonal head beside flipped ones.
    # Cost on this CPU: 0.84x the one-head train call's env steps/s (benchmarks.colour_shape_variant_cost).
    attention_heads: int = 1
    # Critic targets r + γ·V(s') clipped to [−target_bound, target_bound] (None: not clipped).
    # The rewards are bounded (a log q floor, L2 on a bounded view), so every true soft Q is
    # too; the clip stops a critic that bootstraps from its own overestimates from running away
    # (measured on swimmer CPU runs: π_θ's Q at 9.7e3 where returns are below ~300).
    target_bound: Optional[float] = None
    # brax SAC's order: the actor's loss reads the critic as it was before this update (not after
    # its step), so the critic's and the actor's gradient steps do not depend on each other and a
    # GPU may run them at once (with gpim_jax/xla_flags.py's command buffers). Default on; runs
    # saved before it was the default read back with it off (GPIMConfig.from_json).
    parallel_update: bool = True

    def __post_init__(self):
        _check(self.hidden >= 1, f"sac.hidden must be >= 1, got {self.hidden}")
        _check(self.layers >= 1, f"sac.layers must be >= 1, got {self.layers}")
        _check(self.lr > 0, f"sac.lr must be > 0, got {self.lr}")
        _check(0.0 <= self.discount < 1.0, f"sac.discount must be in [0, 1), got {self.discount}")
        _check(0.0 < self.tau <= 1.0, f"sac.tau must be in (0, 1], got {self.tau}")
        _check(self.alpha > 0, f"sac.alpha must be > 0, got {self.alpha}")
        _check(self.batch_size >= 1, f"sac.batch_size must be >= 1, got {self.batch_size}")
        _check(self.target_bound is None or self.target_bound > 0,
               f"sac.target_bound must be > 0 or null, got {self.target_bound}")
        _check(not (self.goal_linear and self.object_attention),
               "sac.goal_linear and sac.object_attention exclude each other (set one)")
        _check(self.attention_toward == 0 or self.object_attention or self.theta_object_attention,
               "sac.attention_toward needs sac.object_attention or sac.theta_object_attention")
        _check(not self.attention_hide_identity or self.object_attention or self.theta_object_attention,
               "sac.attention_hide_identity needs sac.object_attention or sac.theta_object_attention")
        _check(self.attention_bias or self.object_attention or self.theta_object_attention,
               "sac.attention_bias false needs sac.object_attention or sac.theta_object_attention")
        _check(self.attention_init_scale > 0, f"sac.attention_init_scale must be > 0, got {self.attention_init_scale}")
        _check(self.attention_init_scale == 1.0 or self.object_attention or self.theta_object_attention,
               "sac.attention_init_scale needs sac.object_attention or sac.theta_object_attention")
        _check(self.attention_heads >= 1, f"sac.attention_heads must be >= 1, got {self.attention_heads}")
        _check(self.attention_heads == 1 or self.object_attention or self.theta_object_attention,
               "sac.attention_heads needs sac.object_attention or sac.theta_object_attention")
        _check(self.attention_heads == 1 or self.attention_toward == 0,
               "sac.attention_heads > 1 and sac.attention_toward exclude each other (toward follows one head)")
        _check(not (self.object_attention and self.theta_object_attention),
               "sac.object_attention (both policies) and sac.theta_object_attention (π_θ only) exclude each other")


@dataclasses.dataclass(frozen=True)
class DiscConfig:
    hidden: int = 128
    layers: int = 2
    fold_bias: bool = False  # as SACConfig.fold_bias, for q_φ's MLP
    lr: float = 1e-3
    # reward = max(log q_φ(ω|s'), log_q_floor) − log p(ω); None: unbounded. A floor keeps π_θ's
    # critic targets bounded where q_φ is confidently wrong (log q → −∞) about π_θ's states.
    log_q_floor: Optional[float] = None
    # States that render no goal (the env's ``goal_valid`` is False, e.g. a colour-shape agent at
    # no object) carry no skill: with a value here, q_φ does not train on them and they are
    # scored as if log q_φ(ω|s') were this value, for every skill. Without it "being nowhere" is
    # itself a discriminable outcome that one skill can own (measured on colour-shape: one of K=4
    # skills ended at no object). A low value (e.g. the log q floor) makes ending at no goal as bad
    # as being confidently mis-classified; log(1/K) would make it neutral (reward 0). None: such
    # views are scored by q_φ like any other. Envs whose every state renders a goal are unaffected.
    goalless_log_q: Optional[float] = None
    # goalless_log_q applies from this many env steps on (0: from the start). Before that, views
    # at no goal are scored (and trained on) by q_φ like any other, so that skills can form
    # (scored from the start with a low value, q_φ stayed at chance on colour-shape: every skill
    # rushed to the nearest object); after it, a skill that settled on "nowhere" is paid to move.
    goalless_after: int = 0
    # ... and for skill ω from goalless_after + ω·goalless_stagger env steps on (0: all at once).
    # Skills that share "nowhere" are alike; released together they move to the same objects.
    goalless_stagger: int = 0
    # An ensemble of ``ensemble`` discriminators (independent inits, the same batches); q_φ is
    # their mean. With ``disagreement_bonus`` λ > 0, π_μ's reward gets λ times the ensemble's
    # disagreement, H(mean_e q_e(·|s')) − mean_e H(q_e(·|s')) (DISDAIN, Strouse et al. 2022): high
    # where q_φ has not learnt yet, so skills are paid to reach outcomes no skill owns instead of
    # collapsing onto one. π_θ's reward never includes it.
    ensemble: int = 1
    disagreement_bonus: float = 0.0
    # State-marginal exploration for π_μ (the paper's maze section, after Lee et al. 2019):
    # r'_t = λ·[log q_φ(ω|s') − log p(ω)] + (λ − 1)·log q_ν(s'), with q_ν a density model of the
    # views q_φ sees on π_μ's data (a diagonal Gaussian mixture of ``density_components``
    # components, std ≥ ``density_min_std`` in q_φ's [-1, 1] input units, fitted by SGD beside
    # q_φ). λ = 1: plain DIAYN reward (off). π_θ's reward never includes it.
    density_lambda: float = 1.0
    density_components: int = 8
    density_min_std: float = 0.05
    # q_φ also reads the step index of s_{t+1} (1..T, scaled like the view): q_φ(ω|s_{t+1}, t+1).
    # For trajectory goals π_θ is then paid for being where skill ω is *at that step*, which asks
    # it to track g_t in time; without it the reward is the same for ω's states in any order.
    time_input: bool = False

    def __post_init__(self):
        _check(self.hidden >= 1, f"disc.hidden must be >= 1, got {self.hidden}")
        _check(self.lr > 0, f"disc.lr must be > 0, got {self.lr}")
        _check(self.ensemble >= 1, f"disc.ensemble must be >= 1, got {self.ensemble}")
        _check(self.goalless_after >= 0, f"disc.goalless_after must be >= 0, got {self.goalless_after}")
        _check(self.goalless_stagger >= 0, f"disc.goalless_stagger must be >= 0, got {self.goalless_stagger}")
        _check((self.goalless_after == 0 and self.goalless_stagger == 0) or self.goalless_log_q is not None,
               "disc.goalless_after and disc.goalless_stagger need disc.goalless_log_q")
        _check(0.0 <= self.density_lambda <= 1.0, f"disc.density_lambda must be in [0, 1], got {self.density_lambda}")
        _check(self.density_components >= 1, f"disc.density_components must be >= 1, got {self.density_components}")
        _check(self.density_min_std > 0, f"disc.density_min_std must be > 0, got {self.density_min_std}")
        _check(self.disagreement_bonus >= 0, f"disc.disagreement_bonus must be >= 0, got {self.disagreement_bonus}")
        _check(
            self.disagreement_bonus == 0 or self.ensemble >= 2,
            "disc.disagreement_bonus needs disc.ensemble >= 2 (one network cannot disagree with itself)",
        )


@dataclasses.dataclass(frozen=True)
class EncoderConfig:
    """How π_θ reads its goal: ``identity`` (vector goals), ``mlp``, or ``spatial_softmax`` (images).

    ``spatial_softmax``: a patch conv, then a spatial soft-argmax per channel, which returns the
    image coordinates where each channel fires: a coordinate-aware feature for position images.
    ``vae``: the paper's β-VAE disentanglement (§3.3): π_θ reads the posterior mean of
    E(z|g), and E, D learn from Dis_loss = α·recon + β·KL(E(z|g) ‖ N(0, I)) and from π_θ's Q
    loss. Ablations: ``vae_alpha=0`` (w/o Rec), ``vae_beta=0`` (w/o KL), ``vae_policy_grad=False``
    (w/o Pol: no Q-loss gradient into E).
    """

    kind: Literal["auto", "identity", "mlp", "spatial_softmax", "vae"] = "auto"
    channels: int = 16  # spatial_softmax / vae images: patch-conv channels
    patch: int = 5  # spatial_softmax / vae images: patch conv kernel = stride
    features: int = 32  # mlp: output width
    z_dim: int = 2  # vae: dimension of the generative factor z (Table 2: 2 for 2D tasks)
    vae_alpha: float = 1.0  # vae: weight of the reconstruction term (Table 2: α = 1)
    vae_beta: float = 1.0  # vae: weight of the KL term
    vae_policy_grad: bool = True  # vae: π_θ's Q loss trains E too
    # vae: Dis_loss on the first vae_batch goals of each SAC batch only (None = all); the decoder
    # of 50×50×3 images costs more than the rest of π_θ's update on a CPU
    vae_batch: Optional[int] = None
    # vae, image goals: E reads (and D reconstructs) the image re-composited on black
    # (networks.foreground_on_black: the shape's coverage times its colour, the corner pixel taken
    # as the background), so E(z|g) does not depend on a plain background's colour: an explicit
    # invariance prior, not something the β-VAE learns
    foreground: bool = False
    # vae, image goals: z = (colour half, shape half), each from its own pathway of the picture on
    # black (networks.VAEGoalEncoder: the colour half cannot see the shape, the shape half cannot
    # see the colour), and with sac.theta_object_attention each half scores only the object features
    # of its factor (the env's goal_factor_mask): an explicit structural prior, not learnt
    factorised: bool = False
    # vae, envs whose goals come from a finite set (the env's goal_table_views, e.g. colour_shape's
    # 4 combinations): π_θ's replay batches carry each goal's index, and E encodes the G table
    # goals once per update and gathers, the same z as encoding each rendered goal; Dis_loss weights
    # each table goal by its share of the batch (the same loss in expectation, one z sample per
    # distinct goal). A speed-up for image goals (4 images per update, not 128): an optimisation,
    # not a change of the method
    goal_table: bool = False

    def __post_init__(self):
        _check(
            self.kind in ("auto", "identity", "mlp", "spatial_softmax", "vae"),
            f"encoder.kind must be auto, identity, mlp, spatial_softmax or vae, got {self.kind!r}",
        )
        _check(self.channels >= 1, f"encoder.channels must be >= 1, got {self.channels}")
        _check(self.patch >= 1, f"encoder.patch must be >= 1, got {self.patch}")
        _check(self.z_dim >= 1, f"encoder.z_dim must be >= 1, got {self.z_dim}")
        _check(self.vae_alpha >= 0, f"encoder.vae_alpha must be >= 0, got {self.vae_alpha}")
        _check(self.vae_beta >= 0, f"encoder.vae_beta must be >= 0, got {self.vae_beta}")
        _check(self.vae_batch is None or self.vae_batch >= 1, f"encoder.vae_batch must be >= 1 or None, got {self.vae_batch}")
        _check(not self.factorised or self.z_dim % 2 == 0,
               f"encoder.factorised splits z in two halves: encoder.z_dim must be even, got {self.z_dim}")


@dataclasses.dataclass(frozen=True)
class GPIMConfig:
    env: str = "nav2d"
    seed: int = 0
    num_skills: int = 64  # K, ω ~ uniform categorical over K skills
    num_envs: int = 64  # vmapped environments per policy
    goal_render: str = "auto"  # the env's render mode for goals; auto = the env's default
    goal_mode: Literal["final", "trajectory"] = "final"  # g = Render(s_T) or g_t = Render(s_{t+1})
    # π_θ's reward: GPIM's log q_φ(ω|s̃') − log p(ω); "constant" (0, an ablation); two L2 baselines
    # that read the goal's state (privileged): "l2", −‖view(s̃') − goal view‖ / distance_scale, the
    # distance the metric measures (an oracle of it); "l2_state", the paper's *L2 Distance*
    # −‖s̃' − s'_g‖² / l2_sigma on the whole observation (the paper's footnote 7: "directly on the
    # original state space, instead of the distance of the agents' positions"), s'_g the state
    # g_t was rendered from (trajectory goals only); "posterior", GPIM's reward averaged over the
    # skills q_φ gives the goal's own view, Σ_ω q_φ(ω|goal view)·[log q_φ(ω|s̃') − log p(ω)]
    # (Discriminator.posterior_reward), for skills that share the states goals are rendered from
    theta_reward: Literal["discriminator", "posterior", "constant", "l2", "l2_state"] = "discriminator"
    l2_sigma: float = 1.0  # σ of theta_reward "l2_state" (the paper's σ_pixel)
    holdout_goals: str = ""  # a goal set of the env that π_θ never trains on (e.g. "blue_circle")
    # The fraction of each π_θ SAC batch drawn from π_μ's replay buffer instead of π_θ's (0: off).
    # π_μ's transitions, relabelled with the goal of their own episode (g = Render(s_T), its last
    # view, stored as "final_view" with each π_μ item), are valid off-policy data for π_θ: both
    # start from p_0 in the same env. They show π_θ's critic goals reached, including goals π_θ
    # does not reach itself yet (an exploration gap; colour-shape). Items whose goal the env says
    # is no goal (goal_valid) or that lies in holdout_goals are not used: π_θ's own stay there.
    # Trajectory goals: an item of step t gets g_t = Render(s_{t+1}), its own next view, and g_{t+1}
    # (stored as "next_goal_view"): π_μ's rollout is then a demonstration that follows its goals
    # exactly, rewarded as GPIM rewards π_θ (log q_φ(ω|s') − log p(ω) at π_μ's ω).
    theta_mu_share: float = 0.0
    # Hindsight goals for π_θ (trajectory goals only): a fraction of π_θ's batch rows, the last
    # ones (disjoint from theta_mu_share's), are π_θ's own transitions relabelled with the goals
    # its own rollout renders: g_t = Render(s̃_{t+1}), its own next view, g_{t+1} = Render(s̃_{t+2})
    # (stored as "own_next_goal_view"), and ω̂ = argmax_ω q_φ(ω|s̃_{t+1}) as the skill, so the GPIM
    # reward on the row is log q_φ(ω̂|s̃_{t+1}) − log p(ω) = max_ω log q_φ(ω|s̃_{t+1}) − log p(ω).
    # The reward still comes from q_φ alone, but on these rows it is a function of s̃_{t+1} alone
    # (every row is on its goal): what they add is goal-action pairs wherever π_θ went, not only
    # where π_μ's K skills go. theta_hindsight_horizon makes the reward depend on the goal.
    theta_hindsight: float = 0.0
    # theta_hindsight's goals: 0 (default) as above; k >= 1: HER's "future" goals, held fixed, the
    # view of s̃_{t+1+j} of π_θ's own episode, j uniform in 0..k-1 (clipped at T), as g_t and
    # g_{t+1}, and ω̂ = argmax_ω q_φ(ω|that view) as the skill. The row's reward
    # log q_φ(ω̂|s̃_{t+1}) − log p(ω) then depends on the goal: high where s̃_{t+1} lies in the
    # goal's skill region. (With disc.time_input, ω̂ reads the goal's view at the row's step.)
    theta_hindsight_horizon: int = 0
    # Skill switches in π_μ's episodes (trajectory goals only): the probability that an env's
    # episode changes skill once, ω_t = ω for t < τ and ω' ~ p(ω) from step τ ~ U{1..T-1} on. The
    # skill is then a [T, B] schedule: π_μ acts on ω_t, its step t is rewarded (and q_φ trained) at
    # ω_t, and π_θ's reward for following g_t is log q_φ(ω_t|s̃_{t+1}) − log p(ω). With one start
    # s_0 and no switches, π_θ's state soon tells which skill's path it is on, so the goals are
    # redundant after the first step; after a switch they are not (g_t turns where s̃_t cannot
    # tell). 0: off, one skill per episode (Algorithm 1).
    skill_switch: float = 0.0
    # π_μ's episodes at random speeds (continuous actions): each training episode's actions are
    # scaled by c ~ U[mu_speed_min, 1], and the scaled action is what is stepped and stored. Its
    # goals then move at speeds from c·(π_μ's) to π_μ's own, and with theta_mu_share its
    # demonstrations show π_θ slow goals followed with small actions, not only the full-speed
    # moves a skill discriminator favours. Evaluation goals stay π_μ's own (c = 1). 1: off.
    mu_speed_min: float = 1.0
    env_kwargs: str = ""  # JSON object of env constructor arguments, e.g. '{"disc_mode": "touch"}'
    updates_per_step: int = 160  # per train_step: SAC updates of each policy and q_φ SGD steps
    # Iterations of the update loop per loop trip (``lax.scan(unroll=...)``); same results, a
    # longer compile. On a GPU each trip of an XLA loop costs host-side launch work.
    update_unroll: int = 1
    # Updates per reading of the update loop's metrics (losses, q, α, entropy, q_φ's accuracy,
    # π_θ's replay reward). 1: every update reports its own, and the train step's metrics are their
    # mean. k > 1: the loop runs updates_per_step / k chunks of k updates that compute no metrics,
    # and after each chunk reads them once from a trial update on fresh replay batches that is not
    # applied (XLA keeps what the metrics need: in the parallel order, the forward passes); the
    # step's metrics are the mean of those readings. The same learning (the same draws and
    # updates). One GPU, k = 64 (benchmarks/RESULTS.md, sessions 47-48): the update 19% shorter, one
    # more copy of it to compile (cold compile 40-51 s against 24-31 s; 26.8 s with the CLI's
    # --xla_gpu_autotune_max_solutions=4). The halfcheetah and swimmer GPU presets set k = 64.
    metrics_every: int = 1
    buffer_size: int = 100_000  # transitions per policy
    total_env_steps: int = 512_000  # both policies' steps together
    steps_per_call: int = 5  # train_steps scanned inside one jitted call (between host logs)
    eval_every: int = 20  # train_steps between evaluations
    checkpoint_every: int = 100  # train_steps between checkpoints
    num_eval_goals: int = 50
    # Overlap Step I and Step II: π_θ follows the goals π_μ rendered in the *previous* train step,
    # rolled in the same batched env step as this step's π_μ, so the env runs T sequential steps
    # per train step instead of 2T (MJX steps cost ~20 ms of latency each on a GPU, whatever the
    # batch up to ~1k envs). The goals are one train step old; everything else is unchanged.
    # Measured on nav2d (README, Benchmarks): the lag makes π_θ learn far worse (goal-file
    # distance 0.158 against 0.056), so it is off by default.
    overlap_rollouts: bool = False
    # Lockstep Step I and Step II (trajectory goals only): π_θ's step t needs only g_t =
    # Render(s_{t+1}), which π_μ reaches one env step earlier, so one scan of T + 1 batched env
    # steps runs π_μ's step t beside π_θ's step t − 1 — the same goals as the sequential rollouts,
    # with no lag, T + 1 sequential env steps per train step instead of 2T. "auto": on where it is
    # exact (trajectory goals, an env whose s̃_0 does not depend on the goal, overlap off).
    lockstep_rollouts: Literal["auto", "on", "off"] = "auto"
    # How the lockstep rollout steps its 2·B envs: "nested", a [2, B] vmap of a vmap of env.step
    # (measured fastest on an H200, session 23); "flat", the same [2, B] states reshaped (free:
    # the same memory) to one [2B] batch for a single vmap, and back. Same trajectories. On this
    # CPU the flat form lowers ~25% faster (the env step alone: 6.0 → 4.4 s, session 38,
    # python -m benchmarks.compile_profile --parts step / --parts step_nested). On one H200
    # (session 39, N = 128, bash benchmarks/s39/p4_sweep.sh) the train call compiled in 23.0 s
    # against 29.2 s but ran 18% slower (1.930 s against 1.630 s), hence "nested". Its cost with
    # the env axis sharded over several devices (data_parallel), where the merge may move data,
    # is not measured.
    lockstep_layout: Literal["nested", "flat"] = "nested"
    # One vmapped SAC update for π_μ and π_θ per update step instead of two in a row (their
    # networks get one shape: the skill one-hot and the goal features are zero-padded to the same
    # width). Same results as two updates (same batches, rewards and keys); fewer, larger kernels
    # on a GPU. "auto": on where it applies (continuous actions, a goal encoder without
    # parameters, i.e. vector goals read as they are); "on" insists.
    fuse_updates: Literal["auto", "on", "off"] = "auto"
    # Data parallelism over the devices (gpim_jax.parallel): "on" shards the envs and the
    # replay buffers along a 1-D device mesh and replicates the parameters; "auto" = on when JAX
    # sees more than one device; "off" = one device.
    data_parallel: Literal["auto", "on", "off"] = "auto"
    # Logical data shards S: the B envs form S equal groups, each buffer S equal blocks (group s
    # writes block s, each update samples batch/S items per block). 0 = the number of devices
    # used (1 when data_parallel is off). A run's numbers depend on S, not on the device count:
    # the same S on 1 or on S devices computes the same thing (up to float reduction order).
    data_shards: int = 0
    # π_θ's rewards from q_φ as it was before its step in this update (as π_μ's are), not after
    # it, so q_φ's step and the SAC steps do not depend on each other and a GPU may run them at
    # once (see sac.parallel_update). Default on; runs saved before read back with it off.
    parallel_disc: bool = True
    sac: SACConfig = SACConfig()
    disc: DiscConfig = DiscConfig()
    encoder: EncoderConfig = EncoderConfig()

    def __post_init__(self):
        _check(self.num_skills >= 2, f"num_skills (K) must be >= 2, got {self.num_skills}")
        if self.env_kwargs:
            json_object(self.env_kwargs, "env_kwargs")
        _check(self.num_envs >= 1, f"num_envs must be >= 1, got {self.num_envs}")
        _check(self.updates_per_step >= 0, f"updates_per_step must be >= 0, got {self.updates_per_step}")
        _check(self.update_unroll >= 1, f"update_unroll must be >= 1, got {self.update_unroll}")
        _check(self.metrics_every >= 1, f"metrics_every must be >= 1, got {self.metrics_every}")
        _check(self.metrics_every == 1 or self.updates_per_step % self.metrics_every == 0,
               f"metrics_every ({self.metrics_every}) must divide updates_per_step ({self.updates_per_step}); "
               f"set metrics_every to a divisor of it (1: every update's own metrics)")
        _check(self.buffer_size >= 1, f"buffer_size must be >= 1, got {self.buffer_size}")
        _check(self.total_env_steps > 0, f"total_env_steps must be > 0, got {self.total_env_steps}")
        _check(self.steps_per_call >= 1, f"steps_per_call must be >= 1, got {self.steps_per_call}")
        _check(self.eval_every >= 1, f"eval_every must be >= 1, got {self.eval_every}")
        _check(self.checkpoint_every >= 1, f"checkpoint_every must be >= 1, got {self.checkpoint_every}")
        _check(self.num_eval_goals >= 1, f"num_eval_goals must be >= 1, got {self.num_eval_goals}")
        _check(self.goal_mode in ("final", "trajectory"), f"goal_mode must be final or trajectory, got {self.goal_mode!r}")
        _check(
            self.theta_reward in ("discriminator", "posterior", "constant", "l2", "l2_state"),
            f"theta_reward must be discriminator, posterior, constant, l2 or l2_state, got {self.theta_reward!r}",
        )
        _check(self.l2_sigma > 0, f"l2_sigma must be > 0, got {self.l2_sigma}")
        _check(0.0 <= self.theta_mu_share < 1.0, f"theta_mu_share must be in [0, 1), got {self.theta_mu_share}")
        if self.theta_mu_share:
            _check(self.mu_share_items >= 1,
                   f"theta_mu_share {self.theta_mu_share} of sac.batch_size {self.sac.batch_size} "
                   "rounds to 0 items (use a larger share or 0)")
        _check(0.0 <= self.skill_switch <= 1.0, f"skill_switch must be in [0, 1], got {self.skill_switch}")
        _check(not self.skill_switch or (self.goal_mode == "trajectory" and not self.overlap_rollouts),
               "skill_switch needs goal_mode trajectory and overlap_rollouts off")
        _check(0.0 < self.mu_speed_min <= 1.0, f"mu_speed_min must be in (0, 1], got {self.mu_speed_min}")
        _check(0.0 <= self.theta_hindsight < 1.0, f"theta_hindsight must be in [0, 1), got {self.theta_hindsight}")
        _check(self.theta_hindsight_horizon >= 0,
               f"theta_hindsight_horizon must be >= 0, got {self.theta_hindsight_horizon}")
        _check(not self.theta_hindsight_horizon or self.theta_hindsight,
               "theta_hindsight_horizon needs theta_hindsight > 0")
        if self.theta_hindsight:
            _check(self.goal_mode == "trajectory",
                   f"theta_hindsight needs goal_mode trajectory (got {self.goal_mode!r})")
            _check(self.hindsight_items >= 1,
                   f"theta_hindsight {self.theta_hindsight} of sac.batch_size {self.sac.batch_size} "
                   "rounds to 0 items (use a larger fraction or 0)")
            _check(self.mu_share_items + self.hindsight_items <= self.sac.batch_size,
                   f"theta_mu_share {self.theta_mu_share} + theta_hindsight {self.theta_hindsight} "
                   "exceed π_θ's batch (their rows are disjoint)")
        _check(
            self.theta_reward != "l2_state" or (self.goal_mode == "trajectory" and not self.overlap_rollouts),
            "theta_reward l2_state needs goal_mode trajectory and overlap_rollouts off "
            "(it reads the state each g_t was rendered from)",
        )
        _check(
            not (self.holdout_goals and self.goal_mode == "trajectory"),
            "holdout_goals needs goal_mode final",
        )
        _check(
            self.lockstep_layout in ("nested", "flat"),
            f"lockstep_layout must be nested or flat, got {self.lockstep_layout!r}",
        )
        _check(
            self.lockstep_rollouts in ("auto", "on", "off"),
            f"lockstep_rollouts must be auto, on or off, got {self.lockstep_rollouts!r}",
        )
        _check(
            self.lockstep_rollouts != "on" or self.goal_mode == "trajectory",
            "lockstep_rollouts on needs goal_mode trajectory (a final goal exists only after π_μ's last step)",
        )
        _check(
            not (self.lockstep_rollouts == "on" and self.overlap_rollouts),
            "lockstep_rollouts on and overlap_rollouts exclude each other",
        )
        _check(
            self.fuse_updates in ("auto", "on", "off"),
            f"fuse_updates must be auto, on or off, got {self.fuse_updates!r}",
        )
        _check(
            self.data_parallel in ("auto", "on", "off"),
            f"data_parallel must be auto, on or off, got {self.data_parallel!r}",
        )
        _check(self.data_shards >= 0, f"data_shards must be >= 0 (0: one per device), got {self.data_shards}")
        if self.data_shards:
            self.check_data_shards(self.data_shards)

    def check_data_shards(self, shards: int, why: str = "") -> None:
        """One-line ConfigError unless the envs, the SAC batch and the buffers split into
        ``shards`` equal parts (``why``: where the count came from, for the message)."""
        name = f"data_shards {shards}{why}"
        for field, value in (("num_envs", self.num_envs), ("sac.batch_size", self.sac.batch_size),
                             ("buffer_size", self.buffer_size)):
            _check(value % shards == 0, f"{field} {value} is not divisible by {name}")
        _check(self.mu_share_items % shards == 0,
               f"theta_mu_share {self.theta_mu_share} x sac.batch_size {self.sac.batch_size} = "
               f"{self.mu_share_items} π_μ items is not divisible by {name}")
        _check(self.hindsight_items % shards == 0,
               f"theta_hindsight {self.theta_hindsight} x sac.batch_size {self.sac.batch_size} = "
               f"{self.hindsight_items} relabelled items is not divisible by {name}")

    @property
    def hindsight_items(self) -> int:
        """round(theta_hindsight · sac.batch_size): π_θ batch rows relabelled with π_θ's own goals."""
        return int(round(self.theta_hindsight * self.sac.batch_size))

    @property
    def mu_share_items(self) -> int:
        """n = round(theta_mu_share · sac.batch_size): π_θ batch rows that may take π_μ items."""
        return int(round(self.theta_mu_share * self.sac.batch_size))

    # -- derived --------------------------------------------------------------------------
    def env_steps_per_train_step(self, episode_length: int) -> int:
        """Env steps of one train_step, both policies counted."""
        return 2 * self.num_envs * episode_length

    def buffer_capacity(self, episode_length: int) -> int:
        """Ring capacity: at least one train_step's transitions."""
        return max(self.buffer_size, self.num_envs * episode_length)

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), indent=2, sort_keys=True)

    @staticmethod
    def from_json(text: str) -> "GPIMConfig":
        raw = json.loads(text)
        sac = dict(raw.get("sac", {}))
        sac.setdefault("stacked_critic", False)  # runs saved before it existed: two critic networks
        sac.setdefault("parallel_update", False)  # runs saved before it was the default: sequential
        sac.setdefault("wide_first", False)  # runs saved before it existed: the stacked first layer
        # options of sessions 43–44 removed in session 45 (measured slower); saved at their
        # defaults they changed nothing
        for sub, name, default in ((sac, "wide_critic", False), (raw, "update_carry", "tree")):
            value = sub.pop(name, default)
            if value != default:
                raise ConfigError(f"this run was saved with {name} = {value!r}, an option removed in session 45; "
                                  "resume it with commit 8ff7346")
        raw["sac"] = SACConfig(**sac)
        raw["disc"] = DiscConfig(**raw.get("disc", {}))
        raw["encoder"] = EncoderConfig(**raw.get("encoder", {}))
        raw.setdefault("data_shards", 1)  # runs saved before data_shards existed: one-block buffers
        raw.setdefault("parallel_disc", False)  # runs saved before it was the default: sequential
        return GPIMConfig(**raw)


def with_overrides(config: GPIMConfig, overrides: dict) -> GPIMConfig:
    """``config`` with fields replaced; nested dicts update the sub-configs (sac, disc, encoder)."""
    kw = {}
    for k, v in overrides.items():
        if not hasattr(config, k):
            raise ConfigError(f"unknown config field {k!r}")
        sub = getattr(config, k)
        if isinstance(v, dict) and dataclasses.is_dataclass(sub):
            unknown = set(v) - {f.name for f in dataclasses.fields(sub)}
            if unknown:
                raise ConfigError(f"unknown {k} field(s): {', '.join(sorted(unknown))}")
            v = dataclasses.replace(sub, **v)
        kw[k] = v
    return dataclasses.replace(config, **kw)


def merge_overrides(first: dict, then: dict) -> dict:
    """One overrides dict equal to applying ``first`` and then ``then`` with :func:`with_overrides`:
    a nested dict (a sub-config: sac, disc, encoder) is merged key by key, anything else replaced."""
    out = dict(first)
    for k, v in then.items():
        out[k] = {**out[k], **v} if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def on_accelerator() -> bool:
    import jax

    return jax.default_backend() in ("gpu", "cuda", "rocm", "tpu")


def preset(env: str, accelerator: Optional[bool] = None) -> GPIMConfig:
    """The default of each environment (the one ``make train ENV=...`` runs): GPIM's defaults with
    the env class's ``preset`` overrides (the CPU preset), and on an accelerator (``accelerator``
    None: whether JAX sees one) its ``gpu_preset`` overrides on top, where the env has one."""
    from envs import env_class

    try:
        cls = env_class(env)
    except ValueError as e:
        raise ConfigError(str(e)) from None
    config = with_overrides(GPIMConfig(env=env), getattr(cls, "preset", {}))
    if accelerator is None:
        accelerator = on_accelerator()
    if accelerator and getattr(cls, "gpu_preset", None):
        config = with_overrides(config, cls.gpu_preset)
    return config
