# mk/arduino.mk - the Arduino library (arduino/Mecanav, docs/arduino.md).
#   make arduino-lib    build/arduino/libraries/Mecanav: arduino/Mecanav with the core's sources
#                       (core/src, core/include) copied into its src/ (the core is not kept twice
#                       in git), and build/arduino/Mecanav.zip for the IDE's "Add .ZIP"
#   make arduino        every example compiled for the Mega (arduino:avr:mega, Debian's
#                       arduino-core-avr with arduino-builder), sizes in build/arduino/sizes.txt
#   make arduino-test   arduino + the GoToGoal example in simavr against the plant (tests/arduino)
.PHONY: arduino-lib arduino arduino-test

ARD_DIR      := $(BUILD)/arduino
ARD_LIB      := $(ARD_DIR)/libraries/Mecanav
ARD_SRC      := $(wildcard arduino/Mecanav/library.properties arduino/Mecanav/src/* arduino/Mecanav/examples/*/*)
ARD_EXAMPLES := $(notdir $(wildcard arduino/Mecanav/examples/*))
ARD_FQBN     := arduino:avr:mega:cpu=atmega2560
# Debian's arduino-builder finds ctags only when told (and avr-gcc 5.4's C++ float.h lacks the
# DECIMAL_DIG that the core's WString.cpp uses).
ARD_BUILDER   = arduino-builder -hardware /usr/share/arduino/hardware -tools /usr/bin \
  -libraries $(CURDIR)/$(ARD_DIR)/libraries -fqbn $(ARD_FQBN) -warnings all \
  -prefs tools.ctags.path=/usr/bin -prefs 'tools.ctags.cmd.path={path}/arduino-ctags' \
  -prefs 'tools.ctags.pattern="{cmd.path}" -u --language-force=c++ -f - --c++-kinds=svpf --fields=KSTtzns --line-directives "{source_file}"' \
  -prefs compiler.cpp.extra_flags=-DDECIMAL_DIG=17

$(ARD_DIR)/.lib-staged: $(ARD_SRC) $(CORE_SRC) $(CORE_HDR) core/sources.txt | $(BUILD)/.debian-ok
	rm -rf $(ARD_LIB) && mkdir -p $(ARD_LIB)/src/mecanav
	cp -r arduino/Mecanav/. $(ARD_LIB)/
	cp $(CORE_SRC) $(wildcard core/src/*.h) $(ARD_LIB)/src/
	cp core/include/mecanav/*.h $(ARD_LIB)/src/mecanav/
	touch $@

$(ARD_DIR)/Mecanav.zip: $(ARD_DIR)/.lib-staged
	rm -f $@ && cd $(ARD_DIR)/libraries && python3 -m zipfile -c $(CURDIR)/$@ Mecanav
arduino-lib: $(ARD_DIR)/.lib-staged $(ARD_DIR)/Mecanav.zip

# One rule per example: build/arduino/<Example>/build/<Example>.ino.elf (+ .hex), log beside it.
define ARD_EXAMPLE_RULE
$(ARD_DIR)/$(1)/build/$(1).ino.elf: $(ARD_DIR)/.lib-staged
	rm -rf $(ARD_DIR)/$(1) && mkdir -p $(ARD_DIR)/$(1)/build
	$$(ARD_BUILDER) -build-path $(CURDIR)/$(ARD_DIR)/$(1)/build $(CURDIR)/$(ARD_LIB)/examples/$(1)/$(1).ino \
	  > $(ARD_DIR)/$(1)/build.log 2>&1 || { cat $(ARD_DIR)/$(1)/build.log; exit 1; }
endef
$(foreach e,$(ARD_EXAMPLES),$(eval $(call ARD_EXAMPLE_RULE,$(e))))

ARD_ELFS := $(foreach e,$(ARD_EXAMPLES),$(ARD_DIR)/$(e)/build/$(e).ino.elf)
arduino: $(ARD_ELFS)
	@for e in $(ARD_EXAMPLES); do avr-size -A $(ARD_DIR)/$$e/build/$$e.ino.elf | \
	  awk -v e=$$e '/^\.text|^\.data|^\.bss/ {s[$$1]=$$2} END {printf "%-20s flash %6d B  RAM %5d B\n", e, s[".text"]+s[".data"], s[".data"]+s[".bss"]}'; \
	done | tee $(ARD_DIR)/sizes.txt

arduino-test: native arduino $(if $(wildcard mk/pil.mk),pil) $(if $(wildcard mk/firmware.mk),firmware)
	$(PY) -m pytest -q tests/arduino

TEST_TARGETS += arduino-test
