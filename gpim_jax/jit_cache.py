"""JAX's persistent compilation cache for the command line: a run, a resume or an evaluation
whose programs were compiled before (same config shapes, same JAX, same device and XLA flags)
loads them from disk instead of compiling them again.

A train call took 19-51 s to compile on the GPUs measured (benchmarks/RESULTS.md, P4); with the
cache, a later run of the same config, another seed of it included (the seed is data), loads it
instead (``python -m benchmarks.cli_cache`` measures the saving: on an H200, halfcheetah's first
train call 55.4 s cold and 15.0 s cached, session 52). It does
not change a first (cold) compile: P4 is measured without it (``benchmarks.gpu`` never turns it
on).

Where: ``$GPIM_JIT_CACHE`` if set to a directory, else ``$XDG_CACHE_HOME/gpim_jax/jit`` (default
``~/.cache/gpim_jax/jit``). ``GPIM_JIT_CACHE=off`` turns it off; the user's own
``JAX_COMPILATION_CACHE_DIR`` (or ``jax_compilation_cache_dir``) wins. JAX keys each entry by the
program, the compile options, the device and the versions, so a changed program compiles anew;
programs that compile in under ``jax_persistent_cache_min_compile_time_secs`` (JAX's default 1 s)
are not stored. Only JAX's compiled executables are kept (not XLA's GPU kernel and autotuning
caches); a failed read or write is a warning (JAX's ``jax_raise_persistent_cache_errors`` off), the
run goes on compiling. The library never turns it on: only ``python -m gpim_jax``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Mapping, Optional

OFF = "off"


def cache_dir(environ: Mapping[str, str]) -> Optional[str]:
    """Where the CLI's own cache goes for this environment (None: ``GPIM_JIT_CACHE=off``)."""
    setting = environ.get("GPIM_JIT_CACHE", "").strip()
    if setting.lower() == OFF:
        return None
    if setting:
        return setting
    base = environ.get("XDG_CACHE_HOME") or str(Path(environ.get("HOME") or Path.home()) / ".cache")
    return str(Path(base) / "gpim_jax" / "jit")


def enable(environ: Optional[Mapping[str, str]] = None) -> Optional[str]:
    """Turn JAX's persistent compilation cache on at :func:`cache_dir` (before anything compiles),
    unless the user set one (``JAX_COMPILATION_CACHE_DIR`` or ``jax_compilation_cache_dir``: kept).
    Returns the directory in use, or None where it is off or cannot be created (nothing changes)."""
    import jax

    env = os.environ if environ is None else environ
    own = env.get("JAX_COMPILATION_CACHE_DIR") or jax.config.jax_compilation_cache_dir
    if own:  # the user's own cache wins, even over GPIM_JIT_CACHE=off: left as it is
        return own
    path = cache_dir(env)
    if path is None:
        return None
    try:
        Path(path).mkdir(parents=True, exist_ok=True)
    except OSError as e:
        print(f"warning: no compilation cache ({path}: {e.strerror}); set GPIM_JIT_CACHE to a writable "
              "directory or to off", file=sys.stderr, flush=True)
        return None
    try:
        # JAX's executables only. By default JAX also points XLA's per-fusion GPU autotuning cache
        # there, which would change later cold compiles of other programs; "none" also keeps out
        # XLA's kernel cache ("all"), which needs CUDA's linker that pip's CUDA lacks (jax-ml/jax#28247)
        jax.config.update("jax_persistent_cache_enable_xla_caches", "none")
    except AttributeError:  # a JAX without the option: no cache rather than XLA's caches
        print("warning: no compilation cache (this JAX cannot keep XLA's caches out of it)", file=sys.stderr, flush=True)
        return None
    jax.config.update("jax_compilation_cache_dir", path)
    return path
