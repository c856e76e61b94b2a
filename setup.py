# The C extension is declared here because cffi's setuptools hook needs setup(); everything else
# is in pyproject.toml. The builder is python/mecanav/_build_native.py.
from setuptools import setup

setup(cffi_modules=["python/mecanav/_build_native.py:ffibuilder"])
