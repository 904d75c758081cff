"""gpim_jax: GPIM (goal-conditioned policy with intrinsic motivation) as pure JAX functions.

Public API::

    from gpim_jax import GPIMConfig, make_env, init_state, make_train_step, make_train_call
    from gpim_jax import SplitTrainCall                            # the step as two programs (GPU)
    from gpim_jax import SAC, SACConfig, Obs, Transition          # reusable SAC
    from gpim_jax import Discriminator, DiscConfig                 # q_φ(ω|s)
    from gpim_jax import buffer_init, buffer_add, buffer_sample    # pure ring buffer
    from gpim_jax import buffer_indices, buffer_take               # sample = take(indices)
    from gpim_jax import train, load_run, make_evaluate            # host loop, runs, metrics
"""

from envs import ENV_NAMES, make_env
from gpim_jax.buffer import ReplayBuffer, buffer_add, buffer_indices, buffer_init, buffer_sample, buffer_take
from gpim_jax.config import ConfigError, DiscConfig, EncoderConfig, GPIMConfig, SACConfig, preset
from gpim_jax.discriminator import Discriminator, DiscState
from gpim_jax.evaluate import final_distance, make_evaluate, make_evaluate_skills, trajectory_distance
from gpim_jax.sac import SAC, Obs, SACState, Transition
from gpim_jax.split_call import SplitTrainCall
from gpim_jax.train import load_run, train
from gpim_jax.train_step import GPIM, GPIMState, init_state, make_train_call, make_train_step

__all__ = [
    "ENV_NAMES", "make_env", "ReplayBuffer", "buffer_add", "buffer_init", "buffer_sample",
    "buffer_indices", "buffer_take",
    "ConfigError", "DiscConfig", "EncoderConfig", "GPIMConfig", "SACConfig", "preset",
    "Discriminator", "DiscState", "final_distance", "make_evaluate", "make_evaluate_skills",
    "trajectory_distance", "SAC", "Obs", "SACState", "Transition", "load_run", "train",
    "GPIM", "GPIMState", "init_state", "make_train_call", "make_train_step", "SplitTrainCall",
]
