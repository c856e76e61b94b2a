# firmware/Makefile - AVR builds of the two boards (Debian gcc-avr 5.4 + avr-libc), -Werror.
# Invoked by mk/firmware.mk (`make firmware`); usable alone: make -C firmware OUT=../build/firmware
# Outputs: $(OUT)/slave.elf/.hex (ATmega32) and $(OUT)/master.elf/.hex (ATmega2560).
ROOT  ?= ..
OUT   ?= $(ROOT)/build/firmware
CC     = avr-gcc
OBJCOPY = avr-objcopy

# The core's sources and warnings (core/core.mk), the AVR flags (flags.mk: FW_OPT, default -O2).
CORE_DIR := $(ROOT)/core
include $(ROOT)/core/core.mk
include $(ROOT)/firmware/flags.mk
COMMON := $(FW_AVR_CFLAGS) \
          -I$(ROOT)/core/include -I$(ROOT)/core/src -I$(ROOT)/hal/include -I$(ROOT)/firmware/common
CORE_CFLAGS := -std=c11 $(COMMON) $(CORE_WARN)
FW_CFLAGS   := -std=gnu11 $(COMMON) $(FW_WARN)
LDFLAGS := $(FW_AVR_LDFLAGS)
# A change of flags rebuilds every object.
FLAG_FILES := $(ROOT)/core/warnings.txt $(ROOT)/firmware/flags.mk

LINK_SRC := $(ROOT)/firmware/common/fwlink.c

SLAVE_SRC  := $(ROOT)/hal/atmega32/hal_atmega32.c $(ROOT)/hal/atmega32/encoder_isr.S $(ROOT)/firmware/slave/slave.c $(LINK_SRC)
MASTER_SRC := $(ROOT)/hal/atmega2560/hal_atmega2560.c $(wildcard $(ROOT)/firmware/master/*.c) $(LINK_SRC)

.PHONY: all clean
all: $(OUT)/slave.hex $(OUT)/master.hex $(OUT)/master-bench.elf $(OUT)/slave-x1.elf

define fw_object # board mcu source srcdir extra-flags
$(OUT)/$(1)/fw/$(basename $(notdir $(3))).o: $(3) $(FLAG_FILES) | $(OUT)/$(1)/fw
	@echo "  CC [$(1)] $$(notdir $$<)"
	@$(CC) -mmcu=$(2) $(FW_CFLAGS) -I$(ROOT)/firmware/$(4) $(5) -MMD -MP -c $$< -o $$@
endef

define build_board # name mcu sources srcdir extra-flags
$(OUT)/$(1)/core/%.o: $(ROOT)/core/src/%.c $(FLAG_FILES) | $(OUT)/$(1)/core
	@echo "  CC [$(1)] $$(notdir $$<)"
	@$(CC) -mmcu=$(2) $(CORE_CFLAGS) -MMD -MP -c $$< -o $$@
$(foreach s,$(3),$(eval $(call fw_object,$(1),$(2),$(s),$(4),$(5))))
$(OUT)/$(1).elf: $(patsubst $(ROOT)/core/src/%.c,$(OUT)/$(1)/core/%.o,$(CORE_SRC)) \
                 $(foreach s,$(3),$(OUT)/$(1)/fw/$(basename $(notdir $(s))).o)
	@echo "  LD $$(notdir $$@)"
	@$(CC) -mmcu=$(2) $(LDFLAGS) $$^ -o $$@ -lm
$(OUT)/$(1)/core $(OUT)/$(1)/fw:
	@mkdir -p $$@
-include $(wildcard $(OUT)/$(1)/core/*.d $(OUT)/$(1)/fw/*.d)
endef
$(eval $(call build_board,slave,atmega32,$(SLAVE_SRC),slave,))
$(eval $(call build_board,master,atmega2560,$(MASTER_SRC),master,))
# x1-decoding variant of the slave (INT0/INT1 on rising edges only), measured by `make cycles`.
$(eval $(call build_board,slave-x1,atmega32,$(SLAVE_SRC),slave,-DHAL_SLV_ENC_DECODING=1))
# Cycle-measurement variant of the master (firmware/master/bench.h), used by `make cycles`.
$(eval $(call build_board,master-bench,atmega2560,$(MASTER_SRC),master,-DFW_BENCH))

$(OUT)/%.hex: $(OUT)/%.elf
	@$(OBJCOPY) -O ihex -R .eeprom $< $@

clean:
	rm -rf $(OUT)
