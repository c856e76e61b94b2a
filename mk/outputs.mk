# mk/outputs.mk - run outputs and the paper reproduction (python/mecanav/outputs.py, python/mecanav/paper/).
# `make paper SEEDS=20 JOBS=2` writes the full report to build/paper (make demo: fewer seeds).
SEEDS ?= 10
.PHONY: paper
paper: native
	$(VENV)/bin/mecanav paper --out $(BUILD)/paper --seeds $(SEEDS) --jobs $(JOBS)
