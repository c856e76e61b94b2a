"""A scenario written for the PIL (with a [pil] table) also runs in the SIL, which ignores it."""

import pytest

from mecanav import scenario
from mecanav.errors import InputError

BASE = {
    "robot": "reference",
    "duration_s": 5.0,
    "route": {"goal": [0.5, 0.0, 0.0]},
}


def test_pil_table_is_accepted_and_ignored_by_the_sil():
    with_pil = scenario.validate({**BASE, "pil": {"faults": {"silence_slave": 1}}})
    without = scenario.validate(dict(BASE))
    assert "pil" not in with_pil
    assert with_pil == without


def test_pil_must_be_a_table():
    with pytest.raises(InputError) as exc:
        scenario.validate({**BASE, "pil": 3})
    assert exc.value.name == "pil"
