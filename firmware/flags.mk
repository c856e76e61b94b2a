# firmware/flags.mk - the AVR compile and link flags the firmware ships with (firmware/Makefile),
# also used by the AVR cycle benches (mk/ctl.mk, mk/core-est.mk) so that their figures are those
# of the code on the boards. Warnings come from core/core.mk (CORE_WARN).
FW_F_CPU       := 16000000UL
FW_OPT         ?= -O2
FW_AVR_CFLAGS  := $(FW_OPT) -ffunction-sections -fdata-sections -DF_CPU=$(FW_F_CPU)
FW_AVR_LDFLAGS := -Wl,--gc-sections
