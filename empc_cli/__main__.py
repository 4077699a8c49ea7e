"""``python -m empc_cli`` — same as the ``empc`` command."""

import sys


def run() -> None:
    from .cli import main

    sys.exit(main())


if __name__ == "__main__":
    run()
