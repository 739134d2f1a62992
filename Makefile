# Two commands do all the set-up on a fresh machine (each builds .venv when it is missing):
#   make run    the main job on the default scene: train the default preset (30 min on a
#               2-core CPU), evaluate it against PRM and OMPL's RRT-Connect and BIT* on
#               100 queries (the learned rows raw and shortcut), print Table 3
#   make test   the test suite
# make bench runs the speed benchmarks (collision checker, environment).
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

export MUJOCO_GL ?= disable
export WANDB_MODE ?= offline

.PHONY: run test lint bench clean

$(STAMP): pyproject.toml
	@# MuJoCo renders without a GPU through OSMesa (Debian's libosmesa6)
	@ldconfig -p | grep -q libOSMesa || { if [ "$$(id -u)" = 0 ]; then \
		apt-get update -qq && apt-get install -y -qq libosmesa6 >/dev/null; \
		else echo "mammrl: rendering needs libosmesa6: sudo apt-get install libosmesa6"; fi; }
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

RUN_DIR ?= outputs/main/sac

run: $(STAMP)
	$(PY) -m mammrl.train hydra.run.dir=$(RUN_DIR)
	$(PY) -m mammrl.evaluate runs.sac=$(RUN_DIR) shortcut=true 'ompl.planners=[rrt_connect,bit_star]' \
		hydra.run.dir=outputs/main/evaluate

test: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m pytest -q -n auto --dist worksteal  # one worker per core (pytest-xdist)

lint: $(STAMP)
	$(PY) -m ruff check . && $(PY) -m ruff format --check .

bench: $(STAMP)
	$(PY) -m mammrl.bench collision --scene dual_arm
	$(PY) -m mammrl.bench env --scene dual_arm
	$(PY) -m mammrl.bench prm --scene dual_arm

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
