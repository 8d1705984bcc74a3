# Two-command quick start (README): `make run` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
PY      = $(VENV)/bin/python
PIP     = $(PY) -m pip
TORCH   = torch==2.13.0

.PHONY: setup run test test-slow test-all bench clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip
	# CPU build of torch first, so the project's torch range is already satisfied.
	$(PIP) install --quiet $(TORCH)
	$(PIP) install --quiet -e ".[test]"
	touch $@

setup: $(VENV)/.installed

# Main job: the Stage I analysis (Tresca maps and summary table) until training lands.
run: setup
	$(PY) -m analytics stage1 --out out/stage1

test: setup
	$(PY) -m pytest -m "not slow" -n 2 -q

test-slow: setup
	$(PY) -m pytest -m slow -n 2 -q

test-all: setup
	$(PY) -m pytest -n 2 -q

bench: setup
	$(PY) benchmarks/bench_halfspace.py
	$(PY) benchmarks/bench_tissue.py
	$(PY) benchmarks/bench_cutting.py
	$(PY) benchmarks/bench_env.py

clean:
	rm -rf $(VENV) out .pytest_cache
