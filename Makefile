# gpim_jax — `make train` creates .venv (jax[cpu] and the rest) on first use, then trains.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
ENV    ?= nav2d
ARGS   ?=

.PHONY: install train test evaluate bench clean-venv

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet --no-compile -e ".[cpu,dev]"
	@# pip byte-compiles what it installs on one core (~40 s of a ~70 s install on a 2-core
	@# machine like CI's); compileall on all cores takes ~20 s, skipping packages nothing here imports
	@# (OpenGL, pip, setuptools, pyasn1_modules: a fifth of the files). Like pip's, its failures
	@# are not fatal.
	$(PY) -m compileall -q -j 0 -x '/site-packages/(OpenGL|pip|setuptools|pyasn1_modules)/' \
	  "$$($(PY) -c 'import sysconfig; print(sysconfig.get_path("purelib"))')" > /dev/null || true
	touch $@

install: $(VENV)/.installed

# PY=... on the command line (a python that already has jax and the packages, e.g. CUDA jax on
# the GPU machine, which has no network): use it as it is and skip the venv
VENV_DEP := $(if $(filter command line,$(origin PY)),,install)

## train the CPU default of ENV (default nav2d); RUN_DIR=... to choose the run directory
train: $(VENV_DEP)
	$(PY) -m gpim_jax train --env $(ENV) $(if $(RUN_DIR),--run-dir $(RUN_DIR)) $(ARGS)

## the test suite (CPU, jitted, <= 10 min; TEST_WORKERS pytest-xdist processes, 1 = none)
TEST_WORKERS ?= 2
test: install
	JAX_PLATFORMS=cpu $(PY) -m pytest tests -q -p no:cacheprovider --timeout 900 --durations=15 $(if $(filter-out 1,$(TEST_WORKERS)),-n $(TEST_WORKERS) --dist loadgroup)

## evaluate RUN_DIR on GOALS (.npy of goal states)
evaluate: $(VENV_DEP)
	$(PY) -m gpim_jax evaluate --run-dir $(RUN_DIR) --goals $(GOALS)

## throughput benchmark (benchmarks/gpu.py, one process): GPIM vs brax SAC vs raw stepping; the small version
## on a CPU-only jax. No install step (the venv of `make install` has CPU jax): on a GPU, PY=<a python with CUDA jax>
bench:
	$(PY) -m benchmarks.gpu $(ARGS)

clean-venv:
	rm -rf $(VENV)
