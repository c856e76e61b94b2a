# mk/ctl.mk - AVR cycle figures of the control modules (PID, position controller, protocol):
#   make ctl-cycles   build bench/avr/ctl_cycles.c for the ATmega32 and the ATmega2560 (-Os, as
#                     the firmware), run both in simavr, print the figures and the fixed/float
#                     PID ratio, write $(BUILD)/ctl-cycles.txt. Part of `make bench`.
.PHONY: ctl-cycles
CTL_DIR   := $(BUILD)/ctl-cycles
CTL_SRC   := core/src/pid.c core/src/pid_q.c core/src/posctl.c core/src/posctl_q.c core/src/posctl_ref.c core/src/fixed.c \
             core/src/protocol.c core/src/kinematics.c core/src/mn_types.c
CTL_AVRCF := -std=c11 -Os -Wall -Wextra -Werror -ffunction-sections -fdata-sections -Wl,--gc-sections \
             -DF_CPU=16000000UL -Icore/include -Icore/src

$(CTL_DIR)/avr_cycles: tools/avr_cycles.c $(BUILD)/.debian-ok
	@mkdir -p $(CTL_DIR)
	gcc -std=gnu11 -O2 -Wall -Wextra -Werror $(shell pkg-config --cflags simavr) $< -o $@ $(shell pkg-config --libs simavr) -lelf

$(CTL_DIR)/ctl_%.elf: bench/avr/ctl_cycles.c $(CTL_SRC) $(wildcard core/include/mecanav/*.h) $(wildcard core/src/*.h) $(BUILD)/.debian-ok
	@mkdir -p $(CTL_DIR)
	avr-gcc -mmcu=$* $(CTL_AVRCF) bench/avr/ctl_cycles.c $(CTL_SRC) -lm -o $@

ctl-cycles: $(CTL_DIR)/avr_cycles $(CTL_DIR)/ctl_atmega32.elf $(CTL_DIR)/ctl_atmega2560.elf
	@set -e; res() { avr-nm $$1 | awk '$$3 == "mn_bench_result" {print $$1}'; }; \
	{ echo "# cycles per call at 16 MHz in simavr (mean of 20), avr-gcc -Os"; \
	  $(CTL_DIR)/avr_cycles $(CTL_DIR)/ctl_atmega32.elf atmega32 $$(res $(CTL_DIR)/ctl_atmega32.elf) \
	    atmega32.pid_float_2motors atmega32.pidq_2motors atmega32.pidq_full_2motors \
	    atmega32.encode_status atmega32.decode_setpoint atmega32.setpoint_frame_bytes; \
	  $(CTL_DIR)/avr_cycles $(CTL_DIR)/ctl_atmega2560.elf atmega2560 $$(res $(CTL_DIR)/ctl_atmega2560.elf) \
	    atmega2560.posctl_step atmega2560.encode_telemetry atmega2560.decode_telemetry atmega2560.telemetry_frame_bytes \
	    atmega2560.posctl_step_cs atmega2560.posctl_step_cs_closed_loop \
	    atmega2560.posctlq_cruise atmega2560.posctlq_braking atmega2560.posctlq_accel \
	    atmega2560.encode_setpoint atmega2560.encode_setpoint_from_q8 atmega2560.encode_setpoint_q; \
	} > $(CTL_DIR)/ctl-cycles.txt; \
	cp $(CTL_DIR)/ctl-cycles.txt $(BUILD)/ctl-cycles.txt; cat $(BUILD)/ctl-cycles.txt; \
	awk '$$1 == "atmega32.pid_float_2motors" {f = $$2} $$1 == "atmega32.pidq_2motors" {q = $$2} \
	  END {printf "fixed/float PID cycle ratio (same gains, two motors): %.3f\n", q / f}' $(BUILD)/ctl-cycles.txt; \
	awk '$$1 == "atmega2560.posctl_step" {a = $$2} $$1 == "atmega2560.posctl_step_cs" {b = $$2} \
	  END {printf "posctl step with cos/sin given / without (same poses): %.3f\n", b / a}' $(BUILD)/ctl-cycles.txt; \
	awk '$$1 == "atmega2560.encode_setpoint_from_q8" {f = $$2} $$1 == "atmega2560.encode_setpoint_q" {q = $$2} \
	  END {printf "setpoint frame encode from 2^-8 rad/s, fixed-point frame / float frame: %.3f (%d cycles saved)\n", q / f, f - q}' $(BUILD)/ctl-cycles.txt

BENCH_TARGETS += ctl-cycles
