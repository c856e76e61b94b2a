# mk/plant.mk - the physics plant (docs/plant.md). Its C tests run in host-test / sanitize-test
# (tests/c/plant), its Python tests in py-test (tests/python/test_plant*.py, test_robot.py).
.PHONY: bench-plant

# Plant substeps per second on one core, with the ratio to a bare rigid-body loop (same run);
# the figures also in $(BUILD)/bench_plant.json, which the bench report reads.
bench-plant: setup
	cmake -S . -B $(BUILD)/host -DCMAKE_BUILD_TYPE=RelWithDebInfo > /dev/null
	cmake --build $(BUILD)/host -j 2 --target bench_bench_plant > /dev/null
	$(BUILD)/host/bench_bench_plant --json $(BUILD)/bench_plant.json

BENCH_TARGETS += bench-plant
