# Quickstart: `make demo` runs the reference controller on the paper's scenario, `make test` runs the tests.
# While working: `make test-main` (the main suite only, no second venv), `make docs` (the site).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# RLlib pins gymnasium 1.2.2 (the main venv has a newer one): its own venv and constraints.
RLLIB_VENV := .venv-rllib
RLLIB_PY := $(RLLIB_VENV)/bin/python
RLLIB_STAMP := $(RLLIB_VENV)/.installed
# BenchMARL 1.5 needs torchrl < 0.12 (the main venv has 0.15): its own venv and constraints.
BENCHMARL_VENV := .venv-benchmarl
BENCHMARL_PY := $(BENCHMARL_VENV)/bin/python
BENCHMARL_STAMP := $(BENCHMARL_VENV)/.installed
export OMP_NUM_THREADS := 1
export MKL_NUM_THREADS := 1
export OPENBLAS_NUM_THREADS := 1
export MPLBACKEND := Agg
# Ray reports usage over the network by default; never here.
export RAY_USAGE_STATS_ENABLED := 0

.PHONY: demo test test-main test-rllib test-benchmarl docs docs-serve lint bench clean venv \
	venv-rllib venv-benchmarl constraints

venv: $(STAMP)

# The versions CI tested are in constraints.txt (refresh: `make constraints`).
$(STAMP): pyproject.toml constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# An unpinned torch pulls a multi-GB CUDA build here: install the CPU build first.
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -c constraints.txt -e ".[train,dev,docs]"
	touch $(STAMP)

venv-rllib: $(RLLIB_STAMP)

$(RLLIB_STAMP): pyproject.toml constraints-rllib.txt
	test -x $(RLLIB_PY) || $(PYTHON) -m venv $(RLLIB_VENV)
	$(RLLIB_PY) -m pip install --quiet --upgrade pip
	$(RLLIB_PY) -m pip install --quiet torch==2.13.0
	$(RLLIB_PY) -m pip install --quiet -c constraints-rllib.txt -e ".[rllib]" pytest hypothesis
	touch $(RLLIB_STAMP)

venv-benchmarl: $(BENCHMARL_STAMP)

# constraints-benchmarl.txt pins torchvision 0.28 (built for torch 2.13; 0.29 pulls a CUDA
# torch 2.14), so it is not refreshed by `make constraints`.
$(BENCHMARL_STAMP): pyproject.toml constraints-benchmarl.txt
	test -x $(BENCHMARL_PY) || $(PYTHON) -m venv $(BENCHMARL_VENV)
	$(BENCHMARL_PY) -m pip install --quiet --upgrade pip
	$(BENCHMARL_PY) -m pip install --quiet torch==2.13.0
	$(BENCHMARL_PY) -m pip install --quiet -c constraints-benchmarl.txt -e ".[benchmarl]" pytest
	touch $(BENCHMARL_STAMP)

demo: $(STAMP)
	$(PY) -m baselines.run_gradient_policy --out out

# The main suite, the documentation site (warnings are errors), then the RLlib and BenchMARL
# smoke tests, each in its own venv.
test: test-main docs test-rllib test-benchmarl

# The quick loop: the main suite only (the slow soak tests are skipped; pytest -m slow runs them).
test-main: $(STAMP)
	$(PY) -m pytest -q

# The documentation site from docs/ and the docstrings (mkdocs-material + mkdocstrings; the docs
# extra) into site/; --strict turns every warning (a broken link, a missing page) into an error.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --quiet

docs-serve: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs serve

# Two training iterations on a local Ray, restore, evaluation episodes (also on Ray); and the env
# and client tests under RLlib's gymnasium 1.2.2 (the main venv has a newer one).
test-rllib: $(RLLIB_STAMP)
	$(RLLIB_PY) -m pytest -q -p no:cacheprovider tests/test_rllib.py tests/test_env.py \
	  tests/test_clients.py

# MAPPO and IPPO for 2 iterations each on the BenchMARL task (batched simulator, one-hop and
# multi-hop, and the ParallelEnv), and the TorchRL adapter under BenchMARL's torchrl 0.11.
test-benchmarl: $(BENCHMARL_STAMP)
	$(BENCHMARL_PY) -m pytest -q -p no:cacheprovider tests/test_benchmarl.py \
	  tests/test_vector_adapters.py

lint: $(STAMP)
	$(VENV)/bin/ruff check .

bench: $(STAMP)
	$(PY) benchmarks/bench_filters.py
	$(PY) benchmarks/bench_information.py

# Refresh both constraints files from fresh, unconstrained installs (then run `make test` and
# commit them). torch stays 2.13.0, installed first.
constraints:
	rm -rf .venv-refresh .venv-refresh-rllib
	$(PYTHON) -m venv .venv-refresh
	.venv-refresh/bin/python -m pip install --quiet torch==2.13.0
	.venv-refresh/bin/python -m pip install --quiet -e ".[train,dev,docs]"
	{ sed -n '/^#/p' constraints.txt; .venv-refresh/bin/python -m pip freeze --exclude-editable \
	  | sed -E 's/^torch==2\.13\.0\+cpu$$/torch==2.13.0/'; } > constraints.txt.new
	mv constraints.txt.new constraints.txt
	$(PYTHON) -m venv .venv-refresh-rllib
	.venv-refresh-rllib/bin/python -m pip install --quiet torch==2.13.0
	.venv-refresh-rllib/bin/python -m pip install --quiet -e ".[rllib]" pytest hypothesis
	{ sed -n '/^#/p' constraints-rllib.txt; .venv-refresh-rllib/bin/python -m pip freeze \
	  --exclude-editable | sed -E 's/^torch==2\.13\.0\+cpu$$/torch==2.13.0/'; } \
	  > constraints-rllib.txt.new
	mv constraints-rllib.txt.new constraints-rllib.txt
	rm -rf .venv-refresh .venv-refresh-rllib

clean:
	rm -rf $(VENV) $(RLLIB_VENV) $(BENCHMARL_VENV) out site .pytest_cache .ruff_cache
