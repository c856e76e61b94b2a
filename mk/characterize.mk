# mk/characterize.mk - `mecanav characterize` in the PIL over 10 seeds (not in `make test`: about
# 6 minutes of harness time per seed; `make pil-test` runs seed 1).
.PHONY: characterize-pil-test
characterize-pil-test: native $(PIL_BIN) $(if $(wildcard mk/firmware.mk),firmware)
	MECANAV_CHARACTERIZE_PIL_SEEDS=1,2,3,4,5,6,7,8,9,10 $(PY) -m pytest -q tests/pil/test_characterize_pil.py
