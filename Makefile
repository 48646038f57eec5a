# The two commands a new user runs: `make demo` and `make test`.
# Both create .venv and install platoonlab with its dev extras when needed.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
EXTRAS ?= dev
comma := ,
STAMP := $(VENV)/.installed-$(subst $(comma),-,$(EXTRAS))
# Kernels compiled into Numba's disk cache at install (python -m platoonlab.warmup --help);
# add "lockstep" to also prepare the sweeps' batch kernel (1-3 min more).
WARMUP ?= linear any stepped

.PHONY: demo test test-fast lint typecheck unit install bench clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[$(EXTRAS)]"
	@$(BIN)/python -m platoonlab.warmup --kernels $(WARMUP)
	@touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	@echo "== 1/4 analysis of the paper's platoon (table two_pf_parameters: examples/paper_tpf.toml)"
	$(BIN)/platoonlab analyze examples/paper_tpf.toml --plot out/string_stability.png
	@echo
	@echo "== 2/4 the paper's experiment: its leader command, braking at -A_0 (examples/paper_experiment.toml)"
	$(BIN)/platoonlab simulate examples/paper_experiment.toml -o out/paper_experiment
	@echo
	@echo "== 3/4 a finding: the same gains under a harder brake, -0.2 m/s^2 (examples/collision_brake.toml)"
	$(BIN)/platoonlab simulate examples/collision_brake.toml -o out/collision_brake
	@echo
	@echo "== 4/4 the same brake with the safety supervisor on (examples/collision_brake_safe.toml)"
	$(BIN)/platoonlab simulate examples/collision_brake_safe.toml -o out/collision_brake_safe
	@echo
	@echo "demo done. The collision in 3/4 is the expected result, not a fault: under a long constant"
	@echo "brake a_0 vehicle 1 (r_1 = 1) tends to the spacing error a_0 (1 - kv h) / kp = -1.05 m, more"
	@echo "than its gap near standstill; the paper's experiment (2/4) brakes gently and ends at rest."
	@echo "In 4/4 the safety supervisor (README 'Safety') trims the commands and the run completes."
	@echo "Figures: out/string_stability.png, out/paper_experiment/*.png, out/collision_brake*/*.png"
	@echo "(README, 'What make demo shows')."

lint: $(STAMP)
	$(BIN)/ruff check src tests bench examples
	$(BIN)/ruff format --check src tests bench examples

typecheck: $(STAMP)
	$(BIN)/mypy src/platoonlab

# Two passes: the tests that may share the machine on every core (at most $(JOBS) workers),
# then the real-time ones (marker `serial`, tests/conftest.py) one at a time.
JOBS ?= 4
unit: $(STAMP)
	$(BIN)/python -m pytest -q -n auto --maxprocesses=$(JOBS) --dist loadfile -m "not serial"
	$(BIN)/python -m pytest -q -m serial

test: lint typecheck unit

# The edit loop: everything but the slow and process-level tests (make test runs them all).
test-fast: $(STAMP)
	$(BIN)/ruff check src tests bench examples
	$(BIN)/python -m pytest -q -n auto --maxprocesses=$(JOBS) --dist loadfile -m "not slow and not process and not serial"
	$(BIN)/python -m pytest -q -m "not slow and not process and serial"

bench: $(STAMP)
	$(BIN)/python bench/run.py

clean:
	rm -rf $(VENV) out .mypy_cache .ruff_cache .pytest_cache
