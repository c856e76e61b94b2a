# core/core.mk - the one build definition of the portable core, for every route that compiles it
# (CMake, the cffi extension, the firmware, the PIL and firmware-test harnesses, fuzzing, the
# cycle benches, tools/size.sh). The data lives in two plain files that CMakeLists.txt,
# python/mecanav/_build_native.py and tools/size.sh read too:
#   core/sources.txt   the core's C files, one per line, relative to core/src (a file added to
#                      core/src and not listed here stops the CMake configure with its name)
#   core/warnings.txt  the warning flags, one per line: every compiler and target gets the same,
#                      so a warning only clang or only avr-gcc gives stops every route
# A route adds its own optimisation, target and sanitizer flags; it does not change these.
# Variables only (included by the top-level Makefile before mk/*.mk, and by firmware/Makefile).
CORE_DIR   ?= core
CORE_SRC   := $(addprefix $(CORE_DIR)/src/,$(file < $(CORE_DIR)/sources.txt))
CORE_WARN  := $(strip $(file < $(CORE_DIR)/warnings.txt))
CORE_HDR   := $(wildcard $(CORE_DIR)/include/mecanav/*.h $(CORE_DIR)/src/*.h)
CORE_CFLAGS := -std=c11 $(CORE_WARN) -I$(CORE_DIR)/include -I$(CORE_DIR)/src
