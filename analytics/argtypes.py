"""Checked argument types and the progress bar shared by the project's command lines.

A ``type=`` of :mod:`argparse` that raises :class:`argparse.ArgumentTypeError` makes argparse
print the usage and ``<prog>: error: argument --name: <why>`` and exit with status 2, as every
command line here does on a bad value; the message names the allowed range.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Iterable
from typing import Any

__all__ = ["number", "integer", "progress"]


def number(low: float = -math.inf, high: float = math.inf, *, low_open: bool = False,
           high_open: bool = False) -> Callable[[str], float]:
    """An argparse type: a finite real number in the interval (bounds closed unless open)."""
    if math.isinf(high):
        allowed = f"{'>' if low_open else '>='} {low:g}"
    else:
        allowed = f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a real number, got {text!r}") from None
        ok_low = value > low if low_open else value >= low
        ok_high = value < high if high_open else value <= high
        if not (math.isfinite(value) and ok_low and ok_high):
            raise argparse.ArgumentTypeError(f"must be a number {allowed}, got {text}")
        return value

    parse.__name__ = "number"  # (argparse names the type in its messages)
    return parse


def integer(low: int, high: int | None = None) -> Callable[[str], int]:
    """An argparse type: an integer >= ``low`` (and <= ``high`` where given)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
        if value < low or (high is not None and value > high):
            allowed = f">= {low}" if high is None else f"in [{low}, {high}]"
            raise argparse.ArgumentTypeError(f"must be an integer {allowed}, got {value}")
        return value

    parse.__name__ = "integer"
    return parse


def progress(items: Iterable[Any] | None = None, *, total: int | None = None, desc: str = "",
             enabled: bool = True, unit: str = "it"):
    """A tqdm progress bar (the library behind stable-baselines3's ``progress_bar``) on
    stderr, shown only when ``enabled`` and stderr is a terminal (a log file or a pipe gets
    none)."""
    from tqdm import tqdm

    return tqdm(items, total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True,
                disable=not (enabled and sys.stderr.isatty()))
