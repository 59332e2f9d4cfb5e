# Set-up-and-go commands; each creates .venv and installs the project first when needed.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LABS := $(sort $(wildcard diagrams/lab*.py))

.PHONY: run test lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# pip's output goes to .venv/install.log, shown only when the install fails.
$(STAMP): $(BIN)/python pyproject.toml
	@echo "installing anno-drake and its dependencies into $(VENV) (log: $(VENV)/install.log)"
	@$(BIN)/python -m pip install --upgrade pip > $(VENV)/install.log 2>&1 \
		&& $(BIN)/python -m pip install -e '.[test]' >> $(VENV)/install.log 2>&1 \
		|| (cat $(VENV)/install.log; exit 1)
	@touch $(STAMP)

# Every lab, headless, with its figures against the seed's; then one report across the labs.
# Under results/: each lab's JSON and standalone replay (<lab>.html), the plots (plots/) and
# the report (report.md).
run: $(STAMP)
	@mkdir -p results/plots
	@set -e; for lab in $(LABS); do \
		name=$$(basename $$lab .py); \
		echo "== $$name"; \
		$(BIN)/python $$lab --json results/$$name.json --plots results/plots \
			--record results/$$name.html; \
		echo; \
	done
	@$(BIN)/python diagrams/report.py results

test: $(STAMP)
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/python -m pip install --quiet ruff
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) results

# Speed: kinematics and IK against Drake's, and every lab's simulated and wall time (the median
# of several runs); the figures also go to results/bench.json.
.PHONY: bench
bench: $(STAMP)
	@mkdir -p results
	$(BIN)/python benchmarks/run_benchmarks.py --json results/bench.json
