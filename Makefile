# The two commands a new user runs: `make demo` and `make test`.
# Both create .venv and install platoonlab with its dev extras when needed.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
EXTRAS ?= dev
comma := ,
STAMP := $(VENV)/.installed-$(subst $(comma),-,$(EXTRAS))

.PHONY: demo test test-fast lint typecheck unit install bench clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[$(EXTRAS)]"
	@touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/platoonlab analyze examples/paper_tpf.toml --plot out/string_stability.png
	$(BIN)/platoonlab simulate examples/paper_tpf.toml -o out
	@echo "note: vehicle 1 (r_1 = 1) meets the leader at the end of its brake-to-stop: the table's"
	@echo "      gains leave e = a0 (1 - kv h) / kp = -1.05 m under -0.2 m/s^2 (README, 'What make demo shows')."

lint: $(STAMP)
	$(BIN)/ruff check src tests bench examples
	$(BIN)/ruff format --check src tests bench examples

typecheck: $(STAMP)
	$(BIN)/mypy src/platoonlab

unit: $(STAMP)
	$(BIN)/python -m pytest -q

test: lint typecheck unit

# The edit loop: everything but the slow and process-level tests (make test runs them all).
test-fast: $(STAMP)
	$(BIN)/ruff check src tests bench examples
	$(BIN)/python -m pytest -q -m "not slow and not process"

bench: $(STAMP)
	$(BIN)/python bench/run.py

clean:
	rm -rf $(VENV) out .mypy_cache .ruff_cache .pytest_cache
