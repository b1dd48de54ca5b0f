# Two commands do the whole set-up on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test lint bench clean install

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[all,test]"
	touch $(STAMP)

demo: $(STAMP)
	VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow $(BIN)/python -m cardiac_unfold.demo -o out/demo

test: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow $(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

bench: $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[all,test,bench]"
	$(BIN)/python benchmarks/bench_cli.py
	$(BIN)/python benchmarks/bench_la_unfold.py
	$(BIN)/python benchmarks/bench_locate.py --offset-mm 0 0.1 1
	$(BIN)/python benchmarks/bench_solvers.py --vertices 100000 1000000 --lam 1

clean:
	rm -rf $(VENV) out build src/*.egg-info .pytest_cache .ruff_cache
