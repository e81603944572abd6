# forcesense: `make demo` runs the main job, `make test` runs ruff and pytest.
# Both create .venv on first use and install what they need; a second run installs nothing.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
# torch is installed first and explicitly, so that pip never picks a multi-GB CUDA build on its own.
# CI and the machines here use the CPU wheel on disk: TORCH_SPEC=torch==2.13.0 make test
TORCH_SPEC ?= torch>=2.3
STAMP := $(VENV)/.installed

.PHONY: demo test bench lint clean

$(BIN)/python:
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "$(PYTHON) not found: install Python 3.11+ or run make PYTHON=python3"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

# The compiled core (setup.py) builds against this environment's Pinocchio, so its build
# dependencies are installed here first and pip builds without isolation.
BUILD_DEPS := "setuptools>=68" wheel "pybind11>=2.12" "cmeel-eigen>=3.4" "pin>=3.7"

$(STAMP): pyproject.toml setup.py $(wildcard src/forcesense/_core/*.cpp src/forcesense/_core/*.hpp) Makefile | $(BIN)/python
	$(BIN)/python -m pip install -q "$(TORCH_SPEC)"
	$(BIN)/python -m pip install -q $(BUILD_DEPS)
	$(BIN)/python -m pip install -q --no-build-isolation -e ".[dev,viz,sim,ros,scale,learn,bench]"
	@$(BIN)/python -c "import forcesense._core as c; print('forcesense core:', c.BACKEND, '-', c.BACKEND_REASON)"
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/forcesense demo --out demo_output

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks examples
	$(BIN)/ruff format --check src tests benchmarks examples
	$(BIN)/mypy src

test: $(STAMP)
	$(BIN)/ruff check src tests benchmarks examples
	FORCESENSE_EXPECT_COMPILED=1 $(BIN)/python -m pytest

bench: $(STAMP)
	@set -e; for b in benchmarks/bench_*.py; do echo "== $$b"; $(BIN)/python $$b; done

clean:
	rm -rf $(VENV) demo_output .pytest_cache .ruff_cache
