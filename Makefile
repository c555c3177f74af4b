# Two entry points for a fresh machine: `make demo` (the main job) and `make test`.
# Both create .venv and install the project with its pinned dependencies first.

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
OUT ?= runs/demo

# Python's bytecode and pytest's rewritten tests are cached in __pycache__ even where the
# environment turns that off: every service a test starts, and every pytest worker,
# would otherwise compile the same sources again.
unexport PYTHONDONTWRITEBYTECODE

.PHONY: demo test test-fast lint bench bench-cli bench-compare bench-calibrate bench-services bench-soak bench-trace-memory bench-safety bench-command-auth bench-trace-tail bench-hmi mutation figures clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/stickslip demo --out $(OUT)

figures: $(STAMP)
	$(BIN)/stickslip figures --out runs/figures

# the fast tier: unit, in-process integration and property tests, on both cores
FAST = not (process or browser or root or slow)

test-fast: $(STAMP)
	$(BIN)/python -m pytest -n auto --dist worksteal -m "$(FAST)"

# everything (what CI runs): the process tests one after another in one session, the
# rest beside them in another (tests/full_tier.py)
test: $(STAMP) lint
	bash deploy/system-packages.sh
	$(BIN)/python tests/full_tier.py

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_emulator.py

bench-cli: $(STAMP)
	$(BIN)/python benchmarks/bench_cli.py

bench-compare: $(STAMP)
	$(BIN)/python benchmarks/bench_compare.py

bench-calibrate: $(STAMP)
	$(BIN)/python benchmarks/bench_calibrate.py

clean:
	rm -rf $(VENV) runs

bench-services: $(STAMP)
	$(BIN)/python benchmarks/bench_services.py

bench-soak: $(STAMP)
	$(BIN)/python benchmarks/bench_soak.py --minutes 10

bench-trace-memory: $(STAMP)
	$(BIN)/python benchmarks/bench_trace_memory.py --minutes 120

bench-safety: $(STAMP)
	$(BIN)/python benchmarks/bench_safety_checks.py

bench-command-auth: $(STAMP)
	$(BIN)/python benchmarks/bench_command_auth.py

bench-trace-tail: $(STAMP)
	$(BIN)/python benchmarks/bench_trace_tail.py

bench-hmi: $(STAMP)
	$(BIN)/python benchmarks/bench_hmi.py --screenshot docs/img/hmi.png

mutation: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[dev,mutation]'
	$(BIN)/python benchmarks/mutation.py --json runs/mutation.json
