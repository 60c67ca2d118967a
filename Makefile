# nlap-local: every target bootstraps what it needs into .venv; a second run is quick.
PYTHON ?= python3.11
VENV   ?= .venv
BIN    := $(VENV)/bin
# reproduce's model: the catalog model that solved the most episodes per hour on 2 cores, and K (episodes in
# flight, --parallel) at its fastest measured (docs/results.md, "make reproduce"); configs/reproduce.toml agrees
MODEL    ?= qwen2.5-coder-0.5b-instruct-q4_k_m
PARALLEL ?= 8
# reproduce-small's model: the catalog model that solves the most episodes in its budget (docs/results.md)
SMALL_MODEL ?= qwen2.5-coder-0.5b-instruct-q4_k_m
# llama-cpp-python builds from source; skipping the multimodal (llava) part halves the build, and
# scripts/llama-cmake-args keeps ggml's AMX kernels out (they segfault here). pip caches the built
# wheel, so only the first install on a machine pays for it.
export CMAKE_ARGS ?= $(shell sh scripts/llama-cmake-args)
PIP    := $(BIN)/python -m pip --disable-pip-version-check
# pip byte-compiles what it installs on one core (about 55 s of the dev install here); installing with
# --no-compile, then compiling on every core (54 s of CPU in 31 s on 2 cores), saved 10-35 s of a fresh
# clone's 100-120 s setup. A file in a newer Python's syntax (torch ships one) fails to compile either way,
# harmlessly: pip says nothing of it, and neither does this.
compile_site = $(1) -m compileall -qq -j 0 "$$($(1) -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')" || true
# The benchmarks `make bench` runs (`nlap bench all --only NAME` for each; empty: all of them).
BENCHES ?= sim backends episode throughput reuse stages fuzz

# The original VIMA-Bench (a checkout, MIT) runs in its own environment, so its old pins (gym 0.21, numpy 1.26)
# never meet the kit's; the kit talks to it through a worker process (nlap_local/vimabench).
VIMABENCH  ?= ../shared/vendor/VIMABench
VIMA_VENV  := .venv-vimabench
VIMA_PIP   := $(VIMA_VENV)/bin/python -m pip --disable-pip-version-check
# gym 0.21's setup.py needs the packaging tools of its time, without build isolation.
VIMA_TOOLS := setuptools==65.5.0 wheel==0.38.4
VIMA_DEPS  := numpy==1.26.4 pybullet torch==2.13.0 kornia opencv-python-headless transforms3d einops dm-tree \
              imageio psutil omegaconf importlib_resources matplotlib

.PHONY: help test test-workers reproduce-small reproduce lint bench golden describer clean-venv vimabench

help:
	@echo "make reproduce-small  set up, fetch Qwen2.5-Coder-0.5B, run the small reproduction (SMALL_MODEL=... for another)"
	@echo "make reproduce        the paper's protocol, 30 episodes per task, 1 h 49 min on 2 cores (MODEL=..., PARALLEL=K)"
	@echo "make test             set up the dev environment and run the tests"
	@echo "make lint             ruff + mypy"
	@echo "make bench            run every benchmark and write BENCHMARKS.md"
	@echo "make golden           regenerate the golden files in fixtures/ (review the diff)"
	@echo "make describer        retrain the learned describer and refit its error preset (about 7 min)"
	@echo "make vimabench        the original VIMA-Bench in .venv-vimabench (VIMABENCH=PATH of a checkout)"

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# Stamps record that an install matches the current pyproject.toml.
$(VENV)/.stamp-run: pyproject.toml | $(BIN)/python
	$(PIP) install --no-compile -e '.[llama]'
	$(call compile_site,$(BIN)/python)
	@touch $@

$(VENV)/.stamp-dev: pyproject.toml | $(BIN)/python
	$(PIP) install --no-compile -e '.[llama,hf,server,ray,dev]'
	$(call compile_site,$(BIN)/python)
	@touch $@ $(VENV)/.stamp-run

# `make test` runs the test files on one pytest-xdist worker per core (at most 8), each worker pinned to its
# own cores (tests/conftest.py), a file's tests together so its module fixtures load once; TEST_WORKERS=0 runs
# them all in this one process.
TEST_WORKERS ?= $(shell n=$$(nproc 2>/dev/null || echo 1); [ "$$n" -gt 8 ] && n=8; echo $$n)
PYTEST_WORKERS = -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder

test: $(VENV)/.stamp-dev
	$(BIN)/python -m pytest $(PYTEST_WORKERS)

# the worker count `make test` uses (.ci/run's offline pass asks for it)
test-workers:
	@echo $(TEST_WORKERS)

# The small sweep (configs/reproduce-small.toml): the paper's 15 tasks at its levels, cot and no_cot, the
# oracle and perfect-text baselines, sized to finish in about 15 minutes on 2 cores. Rerunning resumes.
reproduce-small: $(VENV)/.stamp-run
	$(BIN)/nlap models pull $(SMALL_MODEL)
	$(BIN)/nlap models verify $(SMALL_MODEL)
	$(BIN)/nlap eval --config configs/reproduce-small.toml --model $(SMALL_MODEL) --model oracle --model perfect-text \
		--out runs/reproduce-small

# The paper's protocol (configs/reproduce.toml): 30 episodes per task, hours on 2 cores; `nlap eval` prints
# its ETA before the first episode and updates it as episodes finish. Rerunning resumes.
reproduce: $(VENV)/.stamp-run
	$(BIN)/nlap models pull $(MODEL)
	$(BIN)/nlap models verify $(MODEL)
	$(BIN)/nlap eval --config configs/reproduce.toml --model $(MODEL) --model oracle --model perfect-text \
		--model random --parallel $(PARALLEL) --out runs/reproduce

lint: $(VENV)/.stamp-dev
	$(BIN)/ruff check nlap_local tests
	$(BIN)/mypy

# Every benchmark, one after another, into BENCHMARKS.md (tables, exact commands, the machine); ~25 min,
# plus about 40 min for throughput (its results are kept in runs/bench-throughput and reused: delete it to re-measure).
bench: $(VENV)/.stamp-dev
	$(BIN)/nlap models pull smollm2-135m-instruct-q4_1 qwen2.5-coder-0.5b-instruct-q4_k_m \
		qwen2.5-coder-1.5b-instruct-q4_k_m
	$(BIN)/nlap bench all --out BENCHMARKS.md $(foreach b,$(BENCHES),--only $(b))

# The golden files (the describers' texts; every task's version and episodes): regenerate after a
# deliberate change (bump the task's version first), then review `git diff fixtures/`. No test writes them.
golden: $(VENV)/.stamp-dev
	$(BIN)/python -m nlap_local.eval.describe fixtures/descriptions
	$(BIN)/python -m nlap_local.tasks.golden fixtures/tasks/golden_episodes.json

# The learned describer's weights and card, then the noisy describer's preset fitted to them (deterministic:
# the same machine writes the same files; review `git diff nlap_local/perception/`).
describer: $(VENV)/.stamp-dev
	$(BIN)/nlap describers train
	$(BIN)/nlap describers fit-preset

clean-venv:
	rm -rf $(VENV) $(VIMA_VENV)

# Its setup.py imports pkg_resources and fails under `pip install -e`: a .pth file puts the checkout on sys.path.
vimabench: $(VIMA_VENV)/.stamp
$(VIMA_VENV)/.stamp:
	@test -d "$(VIMABENCH)/vima_bench" || { echo "no VIMA-Bench checkout at $(VIMABENCH): make vimabench VIMABENCH=PATH"; exit 2; }
	$(PYTHON) -m venv $(VIMA_VENV)
	$(VIMA_PIP) install $(VIMA_TOOLS)
	$(VIMA_PIP) install --no-build-isolation gym==0.21.0
	$(VIMA_PIP) install --no-compile $(VIMA_DEPS)
	$(call compile_site,$(VIMA_VENV)/bin/python)
	echo "$(abspath $(VIMABENCH))" > "$$($(VIMA_VENV)/bin/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')/vimabench.pth"
	$(VIMA_VENV)/bin/python -c "import vima_bench" > /dev/null
	@touch $@
