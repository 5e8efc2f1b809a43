# Entry points, each doing all of its own set-up on a fresh machine:
#   make demo   learn a manifold from samples and plan on it (writes PNGs to demo/)
#   make test   run the test suite
#   make docs   build the API reference from the docstrings (HTML in docs/_build/html)
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: setup cpp-deps demo test docs clean

setup: $(STAMP) cpp-deps

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# The CPU build of torch first: a bare torch requirement would pull a multi-GB CUDA build.
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[test,example,docs]'
	touch $(STAMP)

# What tests/test_cpp_export.py compiles with: g++, OMPL and Eigen (scripts/install_cpp_deps.sh) and
# CMake. As root (CI: a fresh Debian machine) they are installed with apt-get, and a failure stops
# here; otherwise a note says that the tests needing them skip. The tests themselves never install.
APT_INSTALL := DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends

cpp-deps:
	@if [ "$$(id -u)" -eq 0 ]; then \
		sh scripts/install_cpp_deps.sh && { command -v cmake >/dev/null || $(APT_INSTALL) cmake \
			|| { apt-get update && $(APT_INSTALL) cmake; }; }; \
	elif ! sh scripts/install_cpp_deps.sh 2>/dev/null || ! command -v cmake >/dev/null; then \
		echo "make: not root: install g++ libompl-dev libeigen3-dev cmake, or the C++ export tests skip"; \
	fi

demo: $(STAMP)
	$(PY) -m learned_constraints_cli.demo --out demo

# Warnings are errors (-W), references to missing objects too (-n): tests/test_docs.py builds it so.
docs: $(STAMP)
	$(PY) -m sphinx -n -W --keep-going -q -b html docs/api docs/_build/html

test: setup
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(PY) -m pytest -q -n auto --dist loadfile

clean:
	rm -rf $(VENV) demo docs/_build
