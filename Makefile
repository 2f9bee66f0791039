# The README's commands. Each target installs the project into .venv first when needed,
# so on a fresh machine `make run` and `make test` are the only commands a user types.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp

.PHONY: install run test bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,plot]'
	touch $(STAMP)

install: $(STAMP)

run: install
	$(VENV)/bin/qcbr demo

test: install
	$(PY) -m pytest -n 2 --dist loadgroup

bench: install
	$(VENV)/bin/qcbr bench retrieval --json
	$(VENV)/bin/qcbr bench composition --json
	$(VENV)/bin/cross bench transport --json
	$(PY) -m sim_bridge bench --json

clean:
	rm -rf $(VENV) .pytest_cache
