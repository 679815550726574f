# Two entry points for a fresh clone: `make reproduce` (the paper's experiment) and `make test`.
# Each creates .venv if it is missing and installs the project with constraints.txt.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
PIP    := $(BIN)/python -m pip install --quiet --disable-pip-version-check -c constraints.txt

.PHONY: reproduce test lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --upgrade pip

reproduce: $(BIN)/python
	$(PIP) -e ".[experiments,train]"
	$(BIN)/linefollow reproduce --out results

test: $(BIN)/python
	$(PIP) -e ".[dev,train,sweep]"
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m linefollow_env.warmup --jobs 2
	SDL_VIDEODRIVER=dummy MPLBACKEND=Agg $(BIN)/python -m pytest -q -n auto --dist loadfile

clean:
	rm -rf $(VENV) results build *.egg-info
