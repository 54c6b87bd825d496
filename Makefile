# The README's two set-up commands: `make run` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= out

.PHONY: run test install lint clean slow bench mpi-runtime

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[dev,mpi]"
	touch $(STAMP)

# The MPI runtime for parallel runs (`mpirun -n 2 daimyo run ...`) and the MPI tests:
# Debian's Open MPI. Needs root (CI runs as root); skipped when mpirun is already there.
mpi-runtime:
	@command -v mpirun >/dev/null 2>&1 || { \
	  apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q \
	    openmpi-bin libopenmpi-dev; }

install: $(STAMP)

run: $(STAMP)
	$(BIN)/daimyo run --budget quick --out $(OUT)/
	@echo "results are in $(OUT)/ (cases.sql, summary.json, plots)"

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) $(OUT) *.egg-info
