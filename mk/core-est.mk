# mk/core-est.mk - core estimation (odometry, slip identifier, calibration; issue 2).
# bench-odometry: host ns per odometry update per mode, ratio to wheels-only in the same run
#   (JSON copy in $(BUILD)/bench_odometry.json for the bench report).
# slip-accuracy: the identifier's accuracy on synthetic single slips, per wheel and method
#   (SLIP_N slips per wheel; model in docs/derivations/slip.md).
.PHONY: bench-odometry slip-accuracy
SLIP_N ?= 1000

bench-odometry: setup
	cmake -S . -B $(BUILD)/host -DCMAKE_BUILD_TYPE=RelWithDebInfo > /dev/null
	cmake --build $(BUILD)/host -j 2 --target bench_bench_odometry > /dev/null
	$(BUILD)/host/bench_bench_odometry --json $(BUILD)/bench_odometry.json

slip-accuracy: native
	PYTHONPATH=tests/python $(PY) tests/python/slip_synth.py $(SLIP_N)

BENCH_TARGETS += bench-odometry
