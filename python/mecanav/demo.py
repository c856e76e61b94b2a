"""``mecanav demo``: the main job (replaced by the paper reproduction once it exists)."""

from __future__ import annotations


def main(args) -> int:
    print("mecanav demo: nothing to run yet", flush=True)
    return 1
