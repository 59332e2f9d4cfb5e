# Set-up-and-go commands; each creates .venv and installs the project first when needed.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LABS := $(sort $(wildcard diagrams/lab*.py))

.PHONY: run test lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# Every lab, headless, with its figures against the seed's; JSON under results/.
run: $(STAMP)
	@mkdir -p results
	@set -e; for lab in $(LABS); do \
		name=$$(basename $$lab .py); \
		echo "== $$name"; \
		$(BIN)/python $$lab --json results/$$name.json; \
		echo; \
	done

test: $(STAMP)
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/python -m pip install --quiet ruff
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) results
