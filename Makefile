# The README's commands. Each target installs the project into .venv first when needed,
# so on a fresh machine `make run` and `make test` are the only commands a user types.
#
# The interpreter .venv is built on (`make PYTHON=python3.12 ...` for another): the distribution's
# /usr/bin/python3 where it is 3.11 or newer and can make a venv, since distributions build CPython
# with profile-guided and link-time optimisation, which a build by pyenv leaves out unless asked
# (the same grid takes about 11 % less CPU on it here: docs/performance.md, "The interpreter");
# else python3 on the PATH.
SYSTEM_PYTHON := /usr/bin/python3
PYTHON ?= $(if $(shell $(SYSTEM_PYTHON) -c 'import sys, ensurepip; sys.exit(sys.version_info < (3, 11))' 2>/dev/null && echo y),$(SYSTEM_PYTHON),python3)
VENV   ?= .venv
PY     := $(VENV)/bin/python
# The stamp names the interpreter .venv was built on: another one builds it anew.
STAMP  := $(VENV)/.installed-stamp
WANTED := $(shell $(PYTHON) -c 'import os, sys; print(os.path.realpath(sys.executable))' 2>/dev/null)
SAME_PYTHON := $(filter $(WANTED),$(shell cat $(STAMP) 2>/dev/null))

.PHONY: install compile test-tools run test bench faults clean FORCE

$(STAMP): pyproject.toml $(if $(SAME_PYTHON),,FORCE)
	$(PYTHON) -m venv $(if $(SAME_PYTHON),,--clear) $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,plot]'
	echo '$(WANTED)' > $(STAMP)

install: $(STAMP)

# Where PYTHONDONTWRITEBYTECODE is set, Python keeps nothing it compiles, and every process of every
# launch (25 in a multi-process match) compiles the project's sources again: compiled once here
# (only what changed since), and read by every process after.
compile: install
	@$(PY) -m compileall -q cross processes qcbr sim_bridge experiment tests

# systemd-analyze, which the test of the systemd units runs, and Debian's headless-capable chromium,
# which the view's browser tests drive: installed with apt-get where missing and make runs as root;
# elsewhere those tests skip, saying why. A failed install never fails the build.
test-tools:
	@command -v systemd-analyze >/dev/null || [ "$$(id -u)" != 0 ] || ! command -v apt-get >/dev/null || \
		{ apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends systemd; } \
		>/dev/null 2>&1 || true
	@command -v chromium >/dev/null || [ "$$(id -u)" != 0 ] || ! command -v apt-get >/dev/null || \
		{ apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium; } \
		>/dev/null 2>&1 || true

# The default experiment: every packaged scene (training, then test) x qcbr, qcbr-paper, metric,
# reactive x 4 paired trials, two launches at a time with the roles inside the simulator's
# process (a few minutes); the table is printed and results/default/ keeps the rest.
run: compile
	$(VENV)/bin/cross experiment --trials 4 --single-process --jobs 2 --out results/default

# Two passes: everything in parallel on both cores, then the tests that time recoveries and clean-ups (the
# manager's restarts and its trust in heartbeats, a killed experiment, the network namespaces, the fault suite, the view's browser latency) alone, so that the other tests'
# load cannot make them miss their deadlines.
SERIAL_TESTS := tests/cross/test_view_browser.py tests/cross/test_cross_manager.py tests/security/test_security_manager_forgery.py tests/security/test_security_flood.py tests/security/test_security_tls.py tests/experiment/test_experiment_run.py tests/experiment/test_learn_run.py tests/processes/test_paired_launches.py tests/netns tests/faults
test: compile test-tools
	$(PY) -m pytest -n 2 --dist loadgroup $(addprefix --ignore=,$(SERIAL_TESTS))
	$(PY) -m pytest $(SERIAL_TESTS)

bench: compile
	$(VENV)/bin/qcbr bench retrieval --json
	$(VENV)/bin/qcbr bench composition --json
	$(VENV)/bin/cross bench transport --json
	$(PY) -m sim_bridge bench --json
	$(PY) -m experiment bench --json

# The whole fault-injection suite and its table, the robots' links paired with UDP as a lossy
# radio needs (docs/operations.md; make test runs a shortened form on TCP).
faults: compile
	$(PY) tests/faults/faults_suite.py --udp-links

clean:
	rm -rf $(VENV) .pytest_cache
