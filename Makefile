# dcg's entry points. `make demo` and `make test` set up .venv on first use, with the exact versions of constraints.txt
# (pyproject.toml holds the ranges dcg works with; docs/dependencies.md).
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: setup demo rollouts test test-slow lint docs pictures hand-pictures

$(VENV)/.installed: pyproject.toml constraints.txt
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c constraints.txt -e '.[dev,robotics]'
	touch $@

setup: $(VENV)/.installed

# The main job: Directed HER against HER Targets on CrossGrid, 2 seeds each (about 5 minutes on 2 cores), then the
# coverage plot and the table of env steps to 50% / 90% target coverage. The runs are Ray Tune trials on a Ray started
# here for the sweep (recipes/sweep.py); finished runs are reused on a second call, interrupted ones resumed.
demo: setup
	$(PY) recipes/sweep.py env=crossgrid goals=directed,targets seeds=0-1 jobs=2 root=results/demo \
		config=recipes/configs/her_grid.yaml cycles=50
	$(PY) recipes/plot_her.py root=results/demo env=crossgrid out=results/demo

rollouts: setup
	$(PY) recipes/random_rollouts.py --out results/rollouts

test: setup
	$(PY) -m pytest -q -m "not slow"

test-slow: setup
	$(PY) -m pytest -q -m slow

# The API reference (Sphinx: autodoc and napoleon over the docstrings, the architecture page, a tutorial), warnings
# as errors, into docs/_build/html.
docs: setup
	rm -rf docs/sphinx/_autosummary
	$(PY) -m sphinx -W --keep-going -q -b html docs/sphinx docs/_build/html

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

pictures: setup
	$(PY) -m dcg.analysis.plotting --out docs

# The Shadow Hand pictures of docs/hand/ (headless MuJoCo through EGL; installs Debian's libegl1 if it is missing).
hand-pictures: setup
	@ldconfig -p | grep -q libEGL.so.1 || (apt-get update -q && apt-get install -y -q libegl1)
	MUJOCO_GL=egl $(PY) -m dcg.analysis.hand_render --out docs/hand
