# The two commands of the README: `make demo` (set up, run the main job) and `make test`.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TORCH_STAMP := $(VENV)/.torch

.PHONY: demo test test-all install clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[test,baselines]"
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

test-all: $(STAMP) $(TORCH_STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadgroup -m "not gpu"

clean:
	rm -rf $(VENV) runs .pytest_cache .hypothesis
