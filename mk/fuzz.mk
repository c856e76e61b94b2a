# mk/fuzz.mk - fuzzing of the wire-protocol decoder (docs/protocol.md).
#   make fuzz [FUZZ_SECONDS=600]  libFuzzer run (clang, ASan+UBSan) on a working copy of the
#                                 corpus in $(BUILD)/fuzz/corpus; new crashes land in
#                                 $(BUILD)/fuzz/artifacts. Prints libFuzzer's final statistics.
#   make fuzz-merge               add the working corpus' new-coverage inputs to the kept corpus
#   make fuzz-replay              (in make test) every file of tests/fuzz/corpus/protocol through
#                                 the harness, built with clang + ASan/UBSan: with the core's
#                                 warnings (core/core.mk) a warning only clang gives stops
#                                 `make test`, not only `make fuzz` (gcc: CMake, cffi, PIL;
#                                 avr-gcc: firmware, size; arm-none-eabi-gcc: size)
#   make fuzz-seeds               regenerate the seed-* inputs from the encoder
.PHONY: fuzz fuzz-merge fuzz-replay fuzz-seeds
FUZZ_SECONDS ?= 600
FUZZ_CORPUS  := tests/fuzz/corpus/protocol
FUZZ_DIR     := $(BUILD)/fuzz
FUZZ_CORE    := $(CORE_SRC)
FUZZ_CFLAGS  := -g -O1 $(CORE_CFLAGS)

$(FUZZ_DIR)/fuzz_protocol: tests/fuzz/fuzz_protocol.c $(FUZZ_CORE) $(CORE_HDR) core/warnings.txt $(BUILD)/.debian-ok
	@mkdir -p $(FUZZ_DIR)
	clang $(FUZZ_CFLAGS) -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
	  tests/fuzz/fuzz_protocol.c $(FUZZ_CORE) -lm -o $@

$(FUZZ_DIR)/replay_protocol: tests/fuzz/fuzz_protocol.c tests/fuzz/fuzz_replay_main.c $(FUZZ_CORE) $(CORE_HDR) core/warnings.txt $(BUILD)/.debian-ok
	@mkdir -p $(FUZZ_DIR)
	clang $(FUZZ_CFLAGS) -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer \
	  tests/fuzz/fuzz_protocol.c tests/fuzz/fuzz_replay_main.c $(FUZZ_CORE) -lm -o $@

$(FUZZ_DIR)/gen_seeds: tests/fuzz/gen_seeds.c $(FUZZ_CORE) $(CORE_HDR) core/warnings.txt $(BUILD)/.debian-ok
	@mkdir -p $(FUZZ_DIR)
	$(CC) $(FUZZ_CFLAGS) tests/fuzz/gen_seeds.c $(FUZZ_CORE) -lm -o $@

fuzz-seeds: $(FUZZ_DIR)/gen_seeds
	$(FUZZ_DIR)/gen_seeds $(FUZZ_CORPUS)

fuzz: $(FUZZ_DIR)/fuzz_protocol
	@mkdir -p $(FUZZ_DIR)/corpus $(FUZZ_DIR)/artifacts
	cp -n $(FUZZ_CORPUS)/* $(FUZZ_DIR)/corpus/
	$(FUZZ_DIR)/fuzz_protocol -max_total_time=$(FUZZ_SECONDS) -print_final_stats=1 -max_len=1024 \
	  -artifact_prefix=$(FUZZ_DIR)/artifacts/ $(FUZZ_DIR)/corpus

fuzz-merge: $(FUZZ_DIR)/fuzz_protocol
	$(FUZZ_DIR)/fuzz_protocol -merge=1 $(FUZZ_CORPUS) $(FUZZ_DIR)/corpus

fuzz-replay: $(FUZZ_DIR)/replay_protocol
	$(FUZZ_DIR)/replay_protocol $(FUZZ_CORPUS)

TEST_TARGETS += fuzz-replay
