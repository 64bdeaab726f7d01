# The two commands: `make demo` (main job on a small default) and `make test`.
VENV ?= .venv
PY := $(VENV)/bin/python
SIM := $(VENV)/bin/simscenes
OUT ?= out/demo
# the torch build setup installs: cpu, cuda or keep (scripts/install_torch.sh)
TORCH ?= cpu

.PHONY: setup demo test test-fast test-minimums lint bench clean

$(VENV)/.setup-done: pyproject.toml scripts/setup.sh scripts/install_torch.sh
	VENV=$(VENV) TORCH=$(TORCH) bash scripts/setup.sh
	touch $@

setup: $(VENV)/.setup-done

demo: setup
	$(SIM) generate demo --out $(OUT)/data --overwrite --quiet --workers 2
	$(SIM) info $(OUT)/data
	$(SIM) preview $(OUT)/data --out $(OUT)/preview.png --overwrite
	rm -rf $(OUT)/run
	$(SIM) train cpu-frozen --data $(OUT)/data --out $(OUT)/run --quiet --set steps=3000 --set adapt_blocks=0 --set eval_every=0
	$(SIM) localize $(OUT)/run --data $(OUT)/data --split train --out $(OUT)/poses_train.txt --overwrite
	$(SIM) localize $(OUT)/run --data $(OUT)/data --split test --out $(OUT)/poses_test.txt --overwrite
	$(SIM) evaluate $(OUT)/run --data $(OUT)/data --split test --out $(OUT)/report --overlays 2
	@echo "demo written to $(OUT)/ (report: $(OUT)/report/metrics.json, frames.csv, trajectories.png, errors.png, weights.png; preview.png)"

test: setup lint
	$(PY) -m pytest -q --durations=15 tests  # the slowest tests named: the suite must stay well under 15 min
	VENV=$(VENV) TORCH=$(TORCH) bash scripts/check_package.sh

test-fast: setup  # the edit-test loop: everything but the slow, Ray and sweep tests (make test runs them all)
	$(PY) -m pytest -q -m "not slow and not ray and not sweep" tests

test-minimums:  # every dependency at its declared minimum (uv's lowest-direct), the fast tests
	TORCH=$(TORCH) bash scripts/check_minimums.sh

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

bench: setup  # the VM's raw speed first: every time below is read beside it
	$(PY) benchmarks/vm_speed.py
	$(PY) benchmarks/render.py
	$(PY) benchmarks/render.py --path
	$(PY) benchmarks/memory.py
	$(PY) benchmarks/train.py

clean:
	rm -rf out .pytest_cache
