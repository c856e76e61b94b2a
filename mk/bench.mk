# mk/bench.mk - `make bench`: benchmarks against WPILib and the paper's method (docs/bench.md).
# bench-report runs last (after every other area's bench target, through secondary expansion),
# writes bench/results.json and prints the table. BENCH_SEEDS / BENCH_ARGS override the defaults.
.PHONY: bench-report bench-quick
BENCH_SEEDS ?= 20
BENCH_ARGS  ?=

# The AVR rows need `make cycles` (firmware area), the PIL row the PIL harness and firmware ELFs.
BENCH_REPORT_DEPS := $(if $(wildcard mk/firmware.mk),firmware cycles) $(if $(wildcard mk/pil.mk),pil)

.SECONDEXPANSION:
bench-report: native $(BENCH_REPORT_DEPS) $$(filter-out bench-report,$$(BENCH_TARGETS))
	cmake -S . -B $(BUILD)/host -DCMAKE_BUILD_TYPE=RelWithDebInfo > /dev/null
	cmake --build $(BUILD)/host -j 2 > /dev/null
	$(VENV)/bin/mecanav bench --seeds $(BENCH_SEEDS) --workers 2 --out bench/results.json $(BENCH_ARGS)

# A quick look (3 seeds) without the other areas' benches; not part of `make bench`.
bench-quick: native
	$(VENV)/bin/mecanav bench --seeds 3 --workers 2 --out $(BUILD)/bench-quick.json $(BENCH_ARGS)

BENCH_TARGETS += bench-report
