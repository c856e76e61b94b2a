# mk/pil.mk - processor-in-the-loop co-simulation (issue 7): the firmware ELFs in libsimavr,
# wired to the plant. `make pil` builds build/pil/mecanav-pil; `make pil-test` runs its tests.
# PIL_PLANT_DIR may point at another checkout's plant/ sources (development only).
.PHONY: pil pil-fw pil-test

PIL_DIR        := $(BUILD)/pil
PIL_BIN        := $(PIL_DIR)/mecanav-pil
PIL_PLANT_DIR  ?= .
PIL_SRC        := $(sort $(wildcard pil/src/*.c))
PIL_HDR        := $(wildcard pil/src/*.h)
PIL_LIB_SRC    := $(sort $(wildcard core/src/*.c) $(wildcard $(PIL_PLANT_DIR)/plant/src/*.c))
PIL_CFLAGS     := -std=c11 -O2 -g -Wall -Wextra -Werror -Wshadow \
                  -Ipil/src -Icore/include -Icore/src -I$(PIL_PLANT_DIR)/plant/include -Ihal/include \
                  $(patsubst -I%,-isystem %,$(shell pkg-config --cflags simavr 2>/dev/null))
PIL_LDLIBS     := $(shell pkg-config --libs simavr 2>/dev/null) -lelf -lutil -lm

pil: $(PIL_BIN)

$(PIL_BIN): $(PIL_SRC) $(PIL_HDR) $(PIL_LIB_SRC) hal/include/hal/pins.h mk/pil.mk | $(BUILD)/.debian-ok
	@test -f $(PIL_PLANT_DIR)/plant/include/mecanav/plant.h || { echo "pil: plant/include/mecanav/plant.h is missing"; exit 1; }
	@mkdir -p $(PIL_DIR)
	$(CC) $(PIL_CFLAGS) -o $@ $(PIL_SRC) $(PIL_LIB_SRC) $(PIL_LDLIBS)

# Test firmware of the harness's own (tests/pil/fw): exercises every part without the real firmware.
PIL_FW_DIR    := $(PIL_DIR)/fw
PIL_AVR_FLAGS := -std=gnu11 -Os -Wall -Wextra -Werror -DF_CPU=16000000UL -Ihal/include
$(PIL_FW_DIR)/%_m2560.elf: tests/pil/fw/%.c hal/include/hal/pins.h | $(BUILD)/.debian-ok
	@mkdir -p $(PIL_FW_DIR)
	avr-gcc -mmcu=atmega2560 $(PIL_AVR_FLAGS) -o $@ $<
$(PIL_FW_DIR)/%_m32.elf: tests/pil/fw/%.c hal/include/hal/pins.h | $(BUILD)/.debian-ok
	@mkdir -p $(PIL_FW_DIR)
	avr-gcc -mmcu=atmega32 $(PIL_AVR_FLAGS) -o $@ $<

PIL_TEST_FW := $(PIL_FW_DIR)/test_master_m2560.elf $(PIL_FW_DIR)/test_slave_m32.elf
pil-fw: $(PIL_TEST_FW)

# The product firmware (mk/firmware.mk) is built first: tests/pil/test_firmware.py runs it.
pil-test: native $(PIL_BIN) $(PIL_TEST_FW) $(if $(wildcard mk/firmware.mk),firmware)
	$(PY) -m pytest -q tests/pil

TEST_TARGETS += pil-test
