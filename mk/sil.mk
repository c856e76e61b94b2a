# mk/sil.mk - the SIL runner (sil/, python/mecanav/sil.py): its benchmark.
# bench-sil prints the SIL real-time factor of scenarios/default.toml next to the plant alone
# (baseline measured in the same run) and writes $(BUILD)/bench-sil.json.
.PHONY: bench-sil
bench-sil: native
	$(PY) bench/sil_rtf.py --repeat 5 --json $(BUILD)/bench-sil.json

BENCH_TARGETS += bench-sil
