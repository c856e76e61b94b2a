# mk/avr-bench.mk - what the AVR cycle benches share (mk/ctl.mk, mk/core-est.mk): the simavr
# runner tools/avr_cycles.c (on the PIL's chip and ELF-symbol parts) and the compile flags, which
# are the firmware's own (firmware/flags.mk: -O2, sections, F_CPU) with the core's one build
# definition (core/core.mk: sources, warnings), so that a bench figure is that of the shipped code.
include firmware/flags.mk
AVR_CYCLES      := $(BUILD)/tools/avr_cycles
AVR_BENCH_FLAGS := $(CORE_CFLAGS) $(FW_AVR_CFLAGS) $(FW_AVR_LDFLAGS)

# pkg-config runs in the recipe: it is installed by the set-up step (tools/setup-debian.sh).
$(AVR_CYCLES): tools/avr_cycles.c pil/src/pil_chip.c pil/src/pil_chip.h pil/src/pil_elf.c pil/src/pil_elf.h $(BUILD)/.debian-ok
	@mkdir -p $(dir $@)
	gcc -std=gnu11 -O2 $(CORE_WARN) -Ipil/src $$(pkg-config --cflags simavr | sed 's/-I/-isystem /g') \
	  tools/avr_cycles.c pil/src/pil_chip.c pil/src/pil_elf.c -o $@ $$(pkg-config --libs simavr) -lelf
