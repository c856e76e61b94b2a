"""pytest configuration shared by the Python tests.

Hypothesis runs derandomized by default so that `make test` and CI see the same examples on every
run: a property that fails, fails every time (and the example is printed), instead of once in a
while. Set HYPOTHESIS_PROFILE=explore to search with fresh random examples (and more of them).
"""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False, max_examples=1000, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
