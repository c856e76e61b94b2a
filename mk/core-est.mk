# mk/core-est.mk - core estimation (odometry, slip identifier, calibration;
# docs/derivations/odometry.md, slip.md).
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

# odom-cycles: AVR (ATmega2560, the firmware's flags: mk/avr-bench.mk) cycles per odometry update
# in each mode and per calibration sample, measured in simavr (bench/avr/odom_cycles.c; runner
# tools/avr_cycles.c); odomq_*: the fixed-point twin (odometry_q.h), slip-id split into quiet and
# slipping updates.
.PHONY: odom-cycles
ODOM_CYC_DIR := $(BUILD)/odom-cycles

$(ODOM_CYC_DIR)/odom_atmega2560.elf: bench/avr/odom_cycles.c $(CORE_SRC) $(CORE_HDR) core/warnings.txt firmware/flags.mk $(BUILD)/.debian-ok
	@mkdir -p $(ODOM_CYC_DIR)
	avr-gcc -mmcu=atmega2560 $(AVR_BENCH_FLAGS) bench/avr/odom_cycles.c $(CORE_SRC) -lm -o $@

odom-cycles: $(AVR_CYCLES) $(ODOM_CYC_DIR)/odom_atmega2560.elf
	@set -eo pipefail; \
	{ echo "# AVR cycles per call at 16 MHz in simavr (ATmega2560, avr-gcc $(FW_OPT) as the firmware, mean of 32)"; \
	  $(AVR_CYCLES) $(ODOM_CYC_DIR)/odom_atmega2560.elf atmega2560 mn_bench_result odom_wheels odom_lsq_gyro odom_paper_triplet odom_slip_id calib_add_wheels \
	    odomq_wheels odomq_lsq_gyro odomq_paper_triplet odomq_slip_id odomq_slip_id_slipping; \
	} > $(BUILD)/odom-cycles.txt; cat $(BUILD)/odom-cycles.txt

BENCH_TARGETS += odom-cycles

# fused-cycles: AVR (ATmega2560) cycles per update of the fused estimator (odom_fused.h), without
# and with the accelerometer (bench/avr/fused_cycles.c: Timer1 at clk/64, figures x 64 here).
.PHONY: fused-cycles
$(ODOM_CYC_DIR)/fused_atmega2560.elf: bench/avr/fused_cycles.c $(CORE_SRC) $(CORE_HDR) core/warnings.txt firmware/flags.mk $(BUILD)/.debian-ok
	@mkdir -p $(ODOM_CYC_DIR)
	avr-gcc -mmcu=atmega2560 $(AVR_BENCH_FLAGS) bench/avr/fused_cycles.c $(CORE_SRC) -lm -o $@

fused-cycles: $(AVR_CYCLES) $(ODOM_CYC_DIR)/fused_atmega2560.elf
	@set -eo pipefail; \
	{ echo "# AVR cycles per fused update at 16 MHz in simavr (ATmega2560, avr-gcc $(FW_OPT) as the firmware, mean of 16, +-64)"; \
	  $(AVR_CYCLES) $(ODOM_CYC_DIR)/fused_atmega2560.elf atmega2560 mn_bench_result odom_fused odom_fused_accel | awk '{ print $$1, $$2 * 64 }'; \
	} > $(BUILD)/fused-cycles.txt; cat $(BUILD)/fused-cycles.txt

BENCH_TARGETS += fused-cycles
