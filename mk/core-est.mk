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

# odom-cycles: AVR (ATmega2560, -Os) cycles per odometry update in each mode and per calibration
# sample, measured in simavr (bench/avr/odom_cycles.c; runner tools/avr_cycles.c); odomq_*: the
# fixed-point twin (odometry_q.h), slip-id split into quiet and slipping updates.
.PHONY: odom-cycles
ODOM_CYC_DIR := $(BUILD)/odom-cycles
ODOM_CYC_SRC := core/src/odometry.c core/src/odometry_q.c core/src/fixed.c core/src/slip_id.c core/src/calibration.c core/src/kinematics.c core/src/mn_types.c
ODOM_AVRCF   := -std=c11 -Os -Wall -Wextra -Werror -ffunction-sections -fdata-sections -Wl,--gc-sections \
                -DF_CPU=16000000UL -Icore/include -Icore/src

$(ODOM_CYC_DIR)/avr_cycles: tools/avr_cycles.c $(BUILD)/.debian-ok
	@mkdir -p $(ODOM_CYC_DIR)
	gcc -std=gnu11 -O2 -Wall -Wextra -Werror $(shell pkg-config --cflags simavr) $< -o $@ $(shell pkg-config --libs simavr) -lelf

$(ODOM_CYC_DIR)/odom_atmega2560.elf: bench/avr/odom_cycles.c $(ODOM_CYC_SRC) $(wildcard core/include/mecanav/*.h) $(wildcard core/src/*.h) $(BUILD)/.debian-ok
	@mkdir -p $(ODOM_CYC_DIR)
	avr-gcc -mmcu=atmega2560 $(ODOM_AVRCF) bench/avr/odom_cycles.c $(ODOM_CYC_SRC) -lm -o $@

odom-cycles: $(ODOM_CYC_DIR)/avr_cycles $(ODOM_CYC_DIR)/odom_atmega2560.elf
	@set -eo pipefail; e=$(ODOM_CYC_DIR)/odom_atmega2560.elf; \
	a=$$(avr-nm $$e | awk '$$3 == "mn_bench_result" {print $$1}'); \
	{ echo "# AVR cycles per call at 16 MHz in simavr (ATmega2560, avr-gcc -Os, mean of 32)"; \
	  $(ODOM_CYC_DIR)/avr_cycles $$e atmega2560 $$a odom_wheels odom_lsq_gyro odom_paper_triplet odom_slip_id calib_add_wheels \
	    odomq_wheels odomq_lsq_gyro odomq_paper_triplet odomq_slip_id odomq_slip_id_slipping | grep -v "^Loaded"; \
	} > $(BUILD)/odom-cycles.txt; cat $(BUILD)/odom-cycles.txt

BENCH_TARGETS += odom-cycles
