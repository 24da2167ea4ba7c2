# The two commands of the README: `make demo` (set up, run the main job) and `make test`.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TORCH_STAMP := $(VENV)/.torch

.PHONY: demo test test-slow test-all install docs clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[test,baselines,docs]"
	touch $(STAMP)

install: $(STAMP)

# Optional: torch + torch_geometric make the PyG parity test against the source's released
# checkpoints run (it skips, saying so, without them). A failed install is not an error.
$(TORCH_STAMP): $(STAMP)
	$(BIN)/python -m pip install -q "torch==2.13.0" "torch-geometric>=2.5" "opencv-python-headless>=4.8" \
	  || echo "jaxpick: torch / torch_geometric not installed: the PyG parity test will skip"
	touch $(TORCH_STAMP)

demo: $(STAMP)
	$(BIN)/python scripts/main_job.py

test: $(STAMP) $(TORCH_STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadgroup

# The slow tests alone (-m slow: end-to-end training, interruption, packaging, the sharded MJX
# check; about 25 min on one loaded core of the 2-core machine). CI runs them after `make test`.
test-slow: $(STAMP) $(TORCH_STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadgroup -m "slow and not gpu"

test-all: $(STAMP) $(TORCH_STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadgroup -m "not gpu"

# The API reference (docs/api/index.html), generated from the docstrings by pdoc; fails on
# import errors and broken cross references (tests/test_api_docs.py checks the same).
docs: $(STAMP)
	$(BIN)/python scripts/build_api_docs.py --out docs/api

clean:
	rm -rf $(VENV) runs .pytest_cache .hypothesis docs/api
