# The two commands that set everything up on a fresh machine:
#   make test       create .venv if missing, install the project, run the default test suite
#   make reproduce  create .venv if missing, install the project, rebuild the outputs
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
GMSH_LIBS := libglu1-mesa libgl1 libxcursor1 libxft2 libxinerama1 libgomp1
export OPENBLAS_NUM_THREADS ?= 1
export OMP_NUM_THREADS ?= 1
export MPLBACKEND ?= Agg

.PHONY: test test-all reproduce lattice trust finite-sorting repro-fields repro-fine repro-kernels repro-check repro-figures bench charts lint format syslibs clean clean-numba

syslibs:
	@missing=""; for lib in libGLU.so.1 libGL.so.1 libXcursor.so.1 libXft.so.2 libXinerama.so.1 libgomp.so.1; do \
	  ldconfig -p | grep -q "$$lib" || missing="$$missing $$lib"; done; \
	if [ -n "$$missing" ]; then \
	  echo "gmsh needs system libraries that are missing:$$missing"; \
	  if [ "$$(id -u)" = "0" ] && command -v apt-get >/dev/null; then \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(GMSH_LIBS); \
	  else \
	    echo "Run as root:  apt-get update && apt-get install -y $(GMSH_LIBS)"; exit 1; \
	  fi; \
	fi

$(STAMP): pyproject.toml
	@$(MAKE) --no-print-directory syslibs
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev,cad]'
	@touch $(STAMP)

# the suite on TEST_WORKERS processes (pytest-xdist), each test file on one of them: a file's
# module fixtures (meshes, solved fields) are built once; the workers share the mesh/field cache
TEST_WORKERS ?= 2
PYTEST := $(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile

test: $(STAMP)
	$(PYTEST)

test-all: $(STAMP)
	$(PYTEST) -m ""

# PRESET=paper selects the cases' finer preset (longer); meshes and fields are cached
PRESET ?= default
FIGS := outputs/figures
REPORT := outputs/report
# On the two cores, by what each step needs: the cases' fields | kernel compilation, the
# field-free figures and the demo; then the mesh check's finer lattice fields, and, once the
# kernels are ready, the figures, the sieve's trapping statistics, the lattice designs and the
# lattice tilt sweep (its fields are among the cases'); once the finer fields are, the mesh
# check (the finer sieve field and the probes)
reproduce: $(STAMP)
	$(MAKE) --no-print-directory -j2 repro-check repro-figures
	$(PY) -m paper_figures.report --data $(REPORT) --figures $(FIGS)
	@echo "figures and movies in $(FIGS)/, the report in $(REPORT)/report.md"

# the paths on each statistics mesh against the 2x finer mesh (paper_figures.mesh_check; the
# lattices' finer fields solved in repro-fine)
repro-check: $(STAMP) repro-fine repro-kernels
	$(PY) -m paper_figures.mesh_check --out $(REPORT) --preset $(PRESET) --count 4 --rows 30 \
	  --case sieve_trap $(LATTICE_CHECKS) --groups "beta = 1"

# the paper's figures from the finite devices, the sieve's trapping statistics, the designs'
# sorting statistics in their lattices and the oval's tilt sweep in its lattice
repro-figures: $(STAMP) repro-fields repro-kernels
	$(PY) -m paper_figures.fig4_posts --out $(FIGS) --preset $(PRESET)
	$(PY) -m paper_figures.movies --out $(FIGS) --preset $(PRESET)
	$(PY) -m paper_figures.fig3_sieve --out $(FIGS) --preset $(PRESET) --count 24
	$(PY) -m paper_figures.trapping --out $(REPORT) --preset $(PRESET)
	$(PY) -m paper_figures.lattice_sorting --out $(REPORT) --preset $(PRESET) --only designs
	$(PY) -m paper_figures.lattice_sorting --out $(REPORT) --preset $(PRESET) --only tilt

# the finite arrays' sorting (designs, tilt sweep, critical diameter; their side walls bend
# the flow: the lattice runs are the sorting answer), into the report's data folder
finite-sorting: $(STAMP)
	$(PY) -m paper_figures.sorting --out $(REPORT) --preset $(PRESET)

# DLD lattices (issue 16): critical diameters, the designs and the tilt sweep as periodic
# cells, into the report's data folder (about 10 min on 2 cores), then the report
lattice: $(STAMP)
	$(PY) -m paper_figures.lattice_sorting --out $(REPORT)
	$(PY) -m paper_figures.report --data $(REPORT) --figures $(FIGS)

# how far to trust the answers (issue 17): the error budgets of the sieve's trapping, a lattice
# design's displacement per row and a sphere critical diameter (one point in full, then the
# grid against Davis), and inertial against overdamped outcome statistics, into the report's
# data folder, then the report
trust: $(STAMP)
	$(PY) -m paper_figures.trapping_budget --out $(REPORT) --count 12
	$(PY) -m paper_figures.error_budget --out $(REPORT) --count 16 --rows 30
	$(PY) -m paper_figures.dc_budget --out $(REPORT)
	$(PY) -m paper_figures.dc_budget --out $(REPORT) --grid
	$(PY) -m paper_figures.model_outcomes --out $(REPORT) --sieve-count 12
	$(PY) -m paper_figures.report --data $(REPORT) --figures $(FIGS)

LATTICE_CHECKS := --case lattice_circular --case lattice_oval_tilted --case lattice_oval_rotated
repro-fields: $(STAMP)
	$(PY) -m paper_figures.fields --preset $(PRESET)

# the mesh check's finer lattice fields (its finer sieve field is solved in repro-check)
repro-fine: $(STAMP) repro-fields
	$(PY) -m paper_figures.mesh_check --fields-only --preset $(PRESET) --rows 30 $(LATTICE_CHECKS)

repro-kernels: $(STAMP)
	$(PY) -m paper_figures.fig1c_beads --out $(FIGS)
	$(PY) -m paper_figures.fig2_contacts --out $(FIGS)
	$(PY) -m paper_figures.warmup
	$(PY) -m flowfem.demo --out outputs/demo --quiet --rows 4 --posts 2 --h-max 3

bench: $(STAMP)
	$(PY) benchmarks/bench_stokes.py
	$(PY) benchmarks/bench_field.py
	$(PY) benchmarks/bench_tracker.py
	$(PY) benchmarks/bench_stability.py
	$(PY) benchmarks/bench_ensemble.py

# speed against accuracy (issue 6): every chart and its data (JSON + CSV with machine
# information) into docs/charts/, explained in docs/speed_accuracy.md; about 35 min on
# 2 cores (CHARTS_ARGS=--quick: a few minutes, written to outputs/charts-quick/ instead)
CHARTS_ARGS ?=
CHARTS_OUT := $(if $(findstring --quick,$(CHARTS_ARGS)),--out outputs/charts-quick,)
charts: $(STAMP)
	$(PY) -m benchmarks.charts.wp_tracker $(CHARTS_ARGS) $(CHARTS_OUT)
	$(PY) -m benchmarks.charts.stability_maps $(CHARTS_ARGS) $(CHARTS_OUT)
	$(PY) -m benchmarks.charts.model_selection $(CHARTS_ARGS) $(CHARTS_OUT)
	$(PY) -m benchmarks.charts.wp_flow $(CHARTS_ARGS) $(CHARTS_OUT)
	$(PY) -m benchmarks.charts.wp_depth_averaged $(CHARTS_ARGS) $(CHARTS_OUT)

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: $(STAMP)
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

# numba's on-disk cache does not notice edits to a jitted function's callees in other modules:
# after editing tracker/ or flowfem/ kernels, run `make clean-numba`
clean-numba:
	find flowfem tracker -name "*.nbi" -delete -o -name "*.nbc" -delete

clean: clean-numba
	rm -rf $(VENV) outputs .pytest_cache
