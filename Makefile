# The study's entry points. `make reproduce` and `make test` build the virtual
# environment from environment.lock on first use.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
PRESET ?= cpu
# runs in parallel, each with cores/JOBS threads (the cpu preset is timed on 2 cores with 2)
JOBS   ?= 2

.PHONY: env system reproduce smoke test test-float32-avx2 nbval-store benchmarks lock clean-results lab docs docs-check readme

$(BIN)/.installed: environment.lock pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet -r environment.lock
	$(BIN)/pip install --quiet --no-deps -e .
	touch $@

env: $(BIN)/.installed

system: env
	$(BIN)/python -m mbold.system

reproduce: system
	$(BIN)/python -m mbold run --preset $(PRESET) --jobs $(JOBS)

smoke:
	$(MAKE) reproduce PRESET=smoke

# the unit tests, the smoke study and nbval on the stored smoke notebooks (tests/notebooks,
# their learned numbers masked by tests/nbval_sanitize.cfg): two test processes, one thread each,
# the smoke study's file first and its replays last (tests/conftest.py),
# the 25 slowest tests named at the end
NBVAL := --nbval-lax --nbval-current-env --nbval-sanitize-with tests/nbval_sanitize.cfg
PYTEST := OMP_NUM_THREADS=1 $(BIN)/python -m pytest -q -n 2 --dist loadfile --no-loadscope-reorder --durations=25
# (the stored notebooks' kernels keep their results in results/nbval: cleared first, so that
# none resumes what an earlier test session kept)
test: system
	rm -rf results/nbval
	$(PYTEST) $(NBVAL) tests tests/notebooks

# the tests whose numbers depend on the compute path, on the float32/AVX2 path
# (MBOLD_FLOAT32_AVX2=1): on a CPU with native bfloat16 they take the other path here
NUMERIC := tests/test_video.py tests/test_planning.py tests/test_qfunction.py tests/test_nets.py \
           tests/test_dreamer.py tests/test_baselines.py tests/test_sorb.py tests/test_rig.py
test-float32-avx2: export MBOLD_FLOAT32_AVX2 = 1
test-float32-avx2: system
	$(PYTEST) $(NBVAL) $(NUMERIC) tests/notebooks

# JupyterLab on the study from the same locked environment (mbold/study/lab.py)
lab: env
	$(BIN)/python -m mbold.study.lab $(LAB_ARGS)

# the study's website from the committed results of PRESET (docs/build.py), into build/site;
# docs-check opens every page in headless Chromium (Debian's chromium package)
DOCS_PRESET ?= cpu
docs: env
	$(BIN)/python docs/build.py --preset $(DOCS_PRESET)

readme: env
	$(BIN)/python docs/readme.py --preset cpu

docs-check: docs
	$(BIN)/python docs/check.py

# store the executed smoke notebooks the nbval tests compare with
nbval-store: env
	$(BIN)/python tests/store_notebooks.py

benchmarks: system
	$(BIN)/python benchmarks/render.py
	$(BIN)/python benchmarks/collect.py

# Regenerate environment.lock from the dependencies declared in pyproject.toml.
lock: env
	$(BIN)/pip install --quiet pip-tools==7.6.2
	$(BIN)/pip-compile --quiet --extra test --extra lab --extra docs --strip-extras --no-emit-index-url \
	    --no-emit-find-links -o environment.lock pyproject.toml
