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
# Recursive (=), not :=: pkg-config and libsimavr-dev are installed by set-up, which runs after make
# has read this file; these flags must be computed when a recipe runs (tools/check-makefiles.sh).
PIL_CFLAGS      = -std=c11 -O2 -g -Wall -Wextra -Werror -Wshadow \
                  -Ipil/src -Icore/include -Icore/src -I$(PIL_PLANT_DIR)/plant/include -Ihal/include \
                  $(patsubst -I%,-isystem %,$(shell pkg-config --cflags simavr 2>/dev/null))
PIL_LDLIBS      = $(shell pkg-config --libs simavr 2>/dev/null) -lelf -lutil -lm
# core/ and plant/ are compiled as their own build compiles them (their CMake build owns -Werror
# for them); pil/src is -Werror here.
PIL_LIB_CFLAGS := -std=c11 -O2 -g -Icore/include -Icore/src -I$(PIL_PLANT_DIR)/plant/include
PIL_LIB_OBJ    := $(patsubst %.c,$(PIL_DIR)/lib/%.o,$(subst $(PIL_PLANT_DIR)/plant/,plant/,$(PIL_LIB_SRC)))
$(PIL_DIR)/lib/core/src/%.o: core/src/%.c $(wildcard core/include/mecanav/*.h core/src/*.h) | $(BUILD)/.debian-ok
	@mkdir -p $(dir $@)
	$(CC) $(PIL_LIB_CFLAGS) -c -o $@ $<
$(PIL_DIR)/lib/plant/src/%.o: $(PIL_PLANT_DIR)/plant/src/%.c $(wildcard $(PIL_PLANT_DIR)/plant/include/mecanav/*.h core/include/mecanav/*.h) | $(BUILD)/.debian-ok
	@mkdir -p $(dir $@)
	$(CC) $(PIL_LIB_CFLAGS) -c -o $@ $<

pil: $(PIL_BIN)

$(PIL_BIN): $(PIL_SRC) $(PIL_HDR) $(PIL_LIB_OBJ) hal/include/hal/pins.h mk/pil.mk | $(BUILD)/.debian-ok
	@mkdir -p $(PIL_DIR)
	$(CC) $(PIL_CFLAGS) -o $@ $(PIL_SRC) $(PIL_LIB_OBJ) $(PIL_LDLIBS)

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

# Unit tests of the parts' pure functions (cmocka).
PIL_UNIT := $(PIL_DIR)/test_parts
$(PIL_UNIT): tests/pil/test_parts.c $(PIL_SRC) $(PIL_HDR) $(PIL_LIB_OBJ) | $(BUILD)/.debian-ok
	@mkdir -p $(PIL_DIR)
	$(CC) $(PIL_CFLAGS) -o $@ tests/pil/test_parts.c $(filter-out pil/src/pil_main.c,$(PIL_SRC)) $(PIL_LIB_OBJ) \
	  $(PIL_LDLIBS) $(shell pkg-config --libs cmocka 2>/dev/null)

# The product firmware (mk/firmware.mk) is built first: tests/pil/test_firmware.py runs it.
pil-test: native $(PIL_BIN) $(PIL_UNIT) $(PIL_TEST_FW) $(if $(wildcard mk/firmware.mk),firmware)
	$(PIL_UNIT)
	$(PY) -m pytest -q tests/pil

TEST_TARGETS += pil-test

# The harness under AddressSanitizer + UBSan, running every PIL test (not in `make test`: it takes
# twice as long). Leak checking is off: libsimavr's ELF loader keeps its buffers for the process.
PIL_ASAN_BIN := $(PIL_DIR)/mecanav-pil-asan
$(PIL_ASAN_BIN): $(PIL_SRC) $(PIL_HDR) $(PIL_LIB_SRC) hal/include/hal/pins.h | $(BUILD)/.debian-ok
	@mkdir -p $(PIL_DIR)
	$(CC) -std=c11 -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer \
	  -Ipil/src -Icore/include -Icore/src -I$(PIL_PLANT_DIR)/plant/include -Ihal/include \
	  $(patsubst -I%,-isystem %,$(shell pkg-config --cflags simavr 2>/dev/null)) -o $@ $(PIL_SRC) $(PIL_LIB_SRC) $(PIL_LDLIBS)

.PHONY: pil-sanitize
pil-sanitize: native $(PIL_ASAN_BIN) $(PIL_TEST_FW) $(if $(wildcard mk/firmware.mk),firmware)
	ASAN_OPTIONS=detect_leaks=0 MECANAV_PIL_BIN=$(CURDIR)/$(PIL_ASAN_BIN) $(PY) -m pytest -q tests/pil
