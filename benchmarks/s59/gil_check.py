"""Does JAX release Python's lock while XLA compiles? ``python benchmarks/s59/gil_check.py``.

Times a fixed pure-Python loop alone, then while another thread compiles a lowered program. If
the compile held the lock, the loop would wait for the whole compile (seconds); gpim_jax's
split call (gpim_jax/split_call.py) relies on it not doing so. On this repo's 2-core CPU
(session 59): loop 0.11 s alone and 0.11 s during a 4.3 s compile (an earlier inline version:
0.12 s alone, 0.29 s during a 6.1 s compile)."""

import threading
import time

import jax
import jax.numpy as jnp


def f(x):
    for i in range(300):
        x = jnp.sin(x) @ x + i
    return x


def loop() -> float:
    t = time.perf_counter()
    sum(i * i for i in range(3 * 10**6))
    return time.perf_counter() - t


def main() -> None:
    print(f"loop alone {loop():.2f} s")
    lowered = jax.jit(f).lower(jnp.ones((64, 64)))
    took = {}

    def compile_it():
        t = time.perf_counter()
        lowered.compile()
        took["s"] = time.perf_counter() - t

    th = threading.Thread(target=compile_it)
    th.start()
    during = loop()
    th.join()
    print(f"loop during the compile {during:.2f} s; the compile on the other thread {took['s']:.2f} s")


if __name__ == "__main__":
    main()
