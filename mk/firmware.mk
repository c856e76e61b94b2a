# mk/firmware.mk - AVR firmware of the two boards, its simavr tests and cycle measurements.
#   make firmware        build/firmware/{slave,master}.{elf,hex} (+ master-bench.elf), -Werror
#   make size-firmware   flash and RAM of each ELF against the chip's limits
#   make firmware-test   the firmware in simavr (tests/firmware/fwsim.c): RPM loop, watchdog,
#                        gyro parity, master <-> slaves protocol
#   make cycles          measure in simavr, write build/cycles.json and print it
#   make gains           core/include/mecanav/tuning.h from robots/controller.toml (also run by
#                        `make firmware` and `make native` when the TOML is newer)
FW_OUT   := $(BUILD)/firmware
FWSIM    := $(FW_OUT)/fwsim
# fwsim runs on the PIL harness's parts (pil/src, all but its main) and links the core objects
# the PIL builds (mk/pil.mk, core/core.mk flags) and the firmware's link code.
FWSIM_PARTS := $(filter-out pil/src/pil_main.c,$(sort $(wildcard pil/src/*.c)))
FWSIM_CORE  := $(patsubst %.c,$(BUILD)/pil/lib/%.o,$(CORE_SRC))
# The firmware's warnings (firmware/flags.mk): fwsim includes the firmware's headers.
include firmware/flags.mk
FWSIM_WARN  := $(FW_WARN)

.PHONY: firmware size-firmware firmware-test cycles gains

# Gains and limits: robots/controller.toml -> core/include/mecanav/tuning.h (checked in, included by
# the firmware and the SIL; tests/python/test_tuning.py checks it against the TOML). Regenerated in
# a recipe (python3 stdlib tomllib) whenever the TOML is newer; `make gains` does only this.
TUNING_H := core/include/mecanav/tuning.h
$(TUNING_H): robots/controller.toml robots/reference.toml tools/gen_gains.py python/mecanav/tuning.py | $(BUILD)/.debian-ok
	python3 tools/gen_gains.py -o $@
gains: $(TUNING_H)
native: $(TUNING_H)

firmware: $(BUILD)/.debian-ok $(TUNING_H)
	$(MAKE) --no-print-directory -C firmware ROOT=$(CURDIR) OUT=$(CURDIR)/$(FW_OUT) -j2 all

size-firmware: firmware
	tools/size-firmware.sh $(FW_OUT)

# pkg-config runs in the recipe: it is installed by the set-up step (tools/setup-debian.sh).
$(FWSIM): tests/firmware/fwsim.c $(FWSIM_PARTS) $(wildcard pil/src/*.h) firmware/common/fwlink.c $(FWSIM_CORE) firmware/flags.mk \
          $(wildcard firmware/common/*.h firmware/master/*.h firmware/slave/*.h hal/include/hal/*.h) | firmware
	gcc -std=gnu11 -O2 -g $(FWSIM_WARN) -I hal/include -I firmware/common -I firmware/master -I firmware/slave \
	  -I core/include -I core/src -I pil/src $$(pkg-config --cflags simavr | sed 's/-I/-isystem /g') \
	  tests/firmware/fwsim.c $(FWSIM_PARTS) firmware/common/fwlink.c $(FWSIM_CORE) \
	  -o $@ $$(pkg-config --libs simavr) -lelf -lutil -lm

firmware-test: firmware $(FWSIM)
	$(FWSIM) test $(FW_OUT)

cycles: firmware $(FWSIM)
	$(FWSIM) cycles $(FW_OUT) $(BUILD)/cycles.json
	@cat $(BUILD)/cycles.json

TEST_TARGETS += size-firmware firmware-test
