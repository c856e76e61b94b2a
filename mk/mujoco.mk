# mk/mujoco.mk - cross-check of the plant against MuJoCo with explicit rollers (docs/mujoco.md).
# The model file plant/mujoco/mecanum.xml is generated (python -m mecanav.mjcf); its test, the
# short straight/strafe agreement and the geometry checks run in py-test (tests/python/test_crosscheck.py).
.PHONY: crosscheck

# Every profile through both engines: table, JSON and plot in $(BUILD)/crosscheck. Part of `make bench`.
crosscheck: native
	nice $(VENV)/bin/mecanav crosscheck --out $(BUILD)/crosscheck

BENCH_TARGETS += crosscheck
