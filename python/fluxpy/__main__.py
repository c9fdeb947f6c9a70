"""``python -m fluxpy demo [...]``: the main job on a built-in synthetic scene."""

from __future__ import annotations

import sys


def main() -> int:
    """Dispatches the subcommands of ``python -m fluxpy``."""
    if len(sys.argv) < 2 or sys.argv[1] not in ("demo",):
        print(
            "usage: python -m fluxpy demo [--scene NAME] [--out DIR] [--frames N] "
            "[--size WxH] [--seed S]",
            file=sys.stderr,
        )
        return 2
    from .demo import main as demo_main

    return demo_main(sys.argv[2:])


if __name__ == "__main__":
    sys.exit(main())
