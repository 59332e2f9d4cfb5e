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

# Every lab, headless, with its figures against the seed's; then every lab again under each
# realism profile of REALISM_PROFILES, JSON only (no replay, no plots, to keep it short);
# then one report across the labs and the profiles. Under results/: each lab's JSON and
# standalone replay (<lab>.html), its JSON under each profile (<lab>_<profile>.json), the plots
# (plots/) and the report (report.md). A profile's run may end in a safety stop (exit status 6)
# or a collision (5): that is one of its results, written to its JSON and shown in the report,
# and make run goes on; any other failure (a crash, bad input) stops make run.
REALISM_PROFILES := course servo
# The profiles the report gives a column when their JSON is there: make run removes their
# files from an earlier run first, so that the report shows only this run's.
REPORTED_PROFILES := course servo servo_stiff noisy

run: $(STAMP)
	@mkdir -p results/plots
	@set -e; for lab in $(LABS); do \
		name=$$(basename $$lab .py); \
		echo "== $$name"; \
		$(BIN)/python $$lab --json results/$$name.json --plots results/plots \
			--record results/$$name.html; \
		echo; \
	done
	@rm -f $(foreach profile,$(REPORTED_PROFILES),results/lab*_$(profile).json)
	@for profile in $(REALISM_PROFILES); do for lab in $(LABS); do \
		name=$$(basename $$lab .py); \
		json=results/$${name}_$$profile.json; \
		echo "== $$name under --realism $$profile: $$json"; \
		rm -f $$json; \
		status=0; \
		$(BIN)/python $$lab --realism $$profile --json $$json --quiet || status=$$?; \
		case $$status in \
			0) ;; \
			5) echo "   it collided (exit status 5): the report shows it";; \
			6) echo "   the safety stop ended it (exit status 6): the report shows it";; \
			*) echo "make run: $$name under --realism $$profile failed (exit status $$status)" >&2; \
				exit $$status;; \
		esac; \
	done; done; echo
	@$(BIN)/python diagrams/report.py results

# On every core (pytest-xdist); the tests that share an expensive fixture run on one worker
# (tests/conftest.py groups them), so that it is simulated once.
test: $(STAMP)
	$(BIN)/python -m pytest -q -n auto --dist loadgroup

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
