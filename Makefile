# The two commands of the README: `make demo` and `make test`. Each sets itself up on a
# fresh machine (a .venv beside this file, the project installed into it).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-$(shell cat pyproject.toml | cksum | cut -d' ' -f1)
# Foxglove's published JSON Schemas (npm's @foxglove/schemas), that tests/service/test_live.py
# validates the pass logs' well-known-schema messages against
FOXGLOVE_SCHEMAS := $(VENV)/foxglove-schemas.json

.PHONY: demo test lint typecheck pytest bench paper clean browser

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	rm -f $(VENV)/.installed-*
	touch $@

$(FOXGLOVE_SCHEMAS): $(STAMP)
	@command -v npm >/dev/null 2>&1 || { \
	  echo "installing Debian's npm for Foxglove's schemas"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq npm >/dev/null; }
	npm install --silent --no-save --prefix $(VENV)/npm @foxglove/schemas@2.1.0
	node -e 'process.stdout.write(JSON.stringify(require(process.argv[1])))' \
	  "$(CURDIR)/$(VENV)/npm/node_modules/@foxglove/schemas/jsonschema" > $@.tmp
	mv $@.tmp $@

# The HTML report is checked in a real headless browser (Debian's chromium).
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  echo "installing Debian's chromium for the report test"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; }

# The main job: 10 learning passes on the bundled simulator (section 5.2's disturbance,
# the paper's inner loop); the ITAE table pass by pass and out/demo/run-*/learning.png.
demo: $(STAMP)
	$(BIN)/solo-ilc demo --out out/demo

paper: $(STAMP)
	$(BIN)/solo-ilc paper --out out/paper

lint: $(STAMP)
	$(BIN)/ruff check solo_ilc sitl tests
	$(BIN)/ruff format --check solo_ilc sitl tests

typecheck: $(STAMP)
	$(BIN)/mypy

# Two workers, a test file each at a time (module fixtures fly once): the lockstep flights
# wait for their answers (SIM_LSTEP_WAIT), so sharing the cores costs time, not passes.
PYTEST_WORKERS ?= 2
pytest: $(STAMP) $(FOXGLOVE_SCHEMAS) browser
	$(BIN)/pytest -n $(PYTEST_WORKERS) --dist loadfile

test: lint typecheck pytest

bench: $(STAMP)
	$(BIN)/solo-ilc bench

clean:
	rm -rf $(VENV) out .pytest_cache .mypy_cache .ruff_cache
