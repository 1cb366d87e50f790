"""Formatting of data: numbers as the grammar allows them, and the X()/IJK()/R() items that
OnPtMeasReport, OnMoveReportE and Get select."""

from __future__ import annotations

import math
from collections.abc import Sequence

from aacmm_daemon.ippdme.csy import CoordinateSystems
from aacmm_daemon.ippdme.errors import BAD_ARGUMENT, BAD_PROPERTY, INCORRECT_ARGUMENTS, DmeError
from aacmm_daemon.ippdme.machine import Hit
from aacmm_daemon.ippdme.syntax import Argument, Property

POSITION_ITEMS = ("X", "Y", "Z", "IJK")
"""What Get() and OnMoveReportE() report (IJK beside X, Y, Z: the probe direction)."""
HIT_ITEMS = (*POSITION_ITEMS, "R", "ER", "Q")
"""What OnPtMeasReport() may select: R and ER are the ball radius, Q is always 0 (good)."""
DEFAULT_HIT_REPORT = ("X", "Y", "Z")


def number(value: float) -> str:
    """Six decimals (0.001 µm): at most 16 digits for anything an arm can reach."""
    if not math.isfinite(value):
        raise ValueError(f"{value} cannot be sent")
    if abs(value) >= 1e9:
        return f"{value:.6e}"
    text = f"{value:.6f}"
    return "0.000000" if text == "-0.000000" else text


def numbers(values: Sequence[float]) -> str:
    return ", ".join(number(v) for v in values)


def report_items(args: Sequence[Argument], allowed: Sequence[str], method: str) -> tuple[str, ...]:
    """The enumeration of X(), Y()...: known, without arguments, each at most once."""
    if not args:
        raise DmeError(INCORRECT_ARGUMENTS, method)
    items: list[str] = []
    for arg in args:
        if not isinstance(arg, Property) or arg.name not in allowed:
            raise DmeError(BAD_PROPERTY, method)
        if arg.values or arg.name in items:
            raise DmeError(BAD_ARGUMENT, method)
        items.append(arg.name)
    return tuple(items)


def format_items(
    items: Sequence[str], hit: Hit, csy: CoordinateSystems, radius_mm: float | None
) -> str:
    """`X(..), Y(..), IJK(..)` in the selected coordinate system; ValueError if not finite."""
    x, y, z = csy.point(hit.xyz_mm)
    i, j, k = csy.direction(hit.ijk)
    parts = []
    for item in items:
        if item == "X":
            parts.append(f"X({number(x)})")
        elif item == "Y":
            parts.append(f"Y({number(y)})")
        elif item == "Z":
            parts.append(f"Z({number(z)})")
        elif item == "IJK":
            parts.append(f"IJK({numbers((i, j, k))})")
        elif item in ("R", "ER"):
            parts.append(f"{item}({number(radius_mm or 0.0)})")
        else:
            parts.append("Q(0)")
    return ", ".join(parts)
