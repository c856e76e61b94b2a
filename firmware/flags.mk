# firmware/flags.mk - the AVR compile and link flags the firmware ships with (firmware/Makefile),
# also used by the AVR cycle benches (mk/ctl.mk, mk/core-est.mk) so that their figures are those
# of the code on the boards. The core's files get the core's warnings (core/core.mk, CORE_WARN);
# the firmware's own files (hal/, firmware/) these: the same without -Wdouble-promotion, which on
# avr-gcc (double is float) flags no cost, and which firmware headers written for it trip on a host.
FW_WARN        := $(filter-out -Wdouble-promotion,$(CORE_WARN))
FW_F_CPU       := 16000000UL
FW_OPT         ?= -O2
FW_AVR_CFLAGS  := $(FW_OPT) -ffunction-sections -fdata-sections -DF_CPU=$(FW_F_CPU)
FW_AVR_LDFLAGS := -Wl,--gc-sections
