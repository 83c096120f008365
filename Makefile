# Entry points: `make demo` (the whole pipeline on the built-in tiny default), `make table` (the paper's four GRPO
# settings, SEEDS="0 1 2" for the shell-text seeds), `make transfer` (text GRPO against cross-modal recipes; THREADS=N
# sets the torch threads) and `make test`.
# Both create .venv on first use. Without a GPU, torch is the CPU build; set TORCH_SPEC or
# TORCH_INDEX (e.g. https://download.pytorch.org/whl/cpu) to choose another build.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
TORCH_SPEC ?= torch==2.13.0
TORCH_INDEX ?=
HAS_GPU := $(shell command -v nvidia-smi >/dev/null 2>&1 && nvidia-smi -L >/dev/null 2>&1 && echo 1)
export HF_HUB_OFFLINE ?= 1
export HF_DATASETS_OFFLINE ?= 1
export TOKENIZERS_PARALLELISM ?= false
SEEDS ?=

.PHONY: demo table transfer test install bench gpu-check clean

install: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -c "import torch" 2>/dev/null || \
	  $(PY) -m pip install -q $(if $(HAS_GPU),torch,$(TORCH_SPEC)) $(if $(TORCH_INDEX),--index-url $(TORCH_INDEX))
	$(PY) -m pip install -q -e '.[dev,serve]'
	touch $@

demo: install
	$(PY) -m pipeline.demo --config configs/demo.yaml

table: install
	$(PY) -m pipeline.table --output-dir runs/table $(if $(strip $(SEEDS)),--seeds $(SEEDS))

transfer: install
	$(PY) -m pipeline.transfer --config configs/transfer.yaml $(if $(strip $(THREADS)),--num-threads $(THREADS))

test: install
	$(PY) -m pytest -q

bench: install
	$(PY) bench/data_gen_bench.py
	$(PY) bench/rewards_bench.py
	$(PY) bench/generation_bench.py
	$(PY) bench/grpo_overhead_bench.py

gpu-check: install
	$(PY) bench/gpu_check.py --output-dir runs/gpu_check

clean:
	rm -rf runs/demo runs/table runs/transfer .cache
