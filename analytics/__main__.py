"""Command line of the analytics package: ``python -m analytics <command> ...``.

Each command lives in its own module exposing ``register(subparsers)``, which adds a subparser
and sets ``func`` to the function that runs it (returning the process exit code).
"""

from __future__ import annotations

import argparse
import sys

from analytics import fit_cli, stage1_cli


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m analytics",
        description="BladeCut Stage I analytics: the viscoelastic half-space under a blade-edge "
                    "load (Tresca maps, summary) and Prony-series fits of relaxation data. "
                    "'python -m analytics COMMAND --help' describes each command.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    fit_cli.register(sub)
    stage1_cli.register(sub)
    args = parser.parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
