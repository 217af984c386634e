# Quick start:  make demo   |   make test   (make check: the fast tier, while you work)
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
OUT    ?= out/demo
# pytest worker processes (pytest-xdist): both cores of a two-core machine
WORKERS ?= 2

.PHONY: demo test check bench bench-revision format venv clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/cabctl modes
	$(BIN)/cabctl ratios --out $(OUT)
	$(BIN)/cabctl bode --out $(OUT)
	$(BIN)/cabctl poles --out $(OUT)
	$(BIN)/cabctl locus --out $(OUT)
	$(BIN)/cabctl suppress --out $(OUT)

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m pytest -n $(WORKERS) --dist worksteal

# the fast tier: every module, no slow test (pytest -m "not slow")
check: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m pytest -n $(WORKERS) --dist worksteal -m "not slow"

format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) out .pytest_cache .ruff_cache

bench: $(STAMP)
	$(BIN)/python studies/benchmark_engine.py --out out/benchmark
	$(BIN)/python studies/benchmark_sweep.py --out out/benchmark
	$(BIN)/python studies/truck_chassis.py --out out/truck_chassis

# this checkout's speed against an earlier revision, both timed in one run (REV=<revision>;
# default: the last revision before vector lanes)
bench-revision: $(STAMP)
	$(BIN)/python studies/speed_against_revision.py $(if $(REV),--revision $(REV)) \
		--out out/speed_against_revision
