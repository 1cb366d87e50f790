"""Tool properties: the probe library's name and radius, and the GoToPar/PtMeasPar blocks.

A hand-guided arm neither moves nor probes by itself, so the parameter blocks steer nothing;
they exist because inspection software reads and sets them at start-up, and the spec's rules
hold for them (Act within Min..Max, clamped with warning 0504; Min, Max, Def read-only; Act back
to Def when the tool changes).
"""

from __future__ import annotations

from dataclasses import dataclass

from aacmm_daemon.ippdme.errors import (
    BAD_ARGUMENT,
    BAD_PROPERTY,
    OUT_OF_RANGE,
    TOOL_NOT_DEFINED,
    DmeError,
)
from aacmm_daemon.ippdme.machine import Tool
from aacmm_daemon.ippdme.reports import number


@dataclass(frozen=True, slots=True)
class Limits:
    minimum: float
    maximum: float
    default: float


BLOCKS: dict[str, dict[str, Limits]] = {
    "GoToPar": {"Speed": Limits(0.0, 500.0, 50.0), "Accel": Limits(0.0, 1000.0, 100.0)},
    "PtMeasPar": {
        "Speed": Limits(0.0, 100.0, 5.0),
        "Accel": Limits(0.0, 1000.0, 100.0),
        "Approach": Limits(0.0, 50.0, 2.0),
        "Retract": Limits(-1.0, 50.0, 2.0),
        "Search": Limits(0.0, 50.0, 5.0),
    },
}
SUFFIXES = {"Act", "Max", "Min", "Def"}
TOOL_FIELDS = {"Name": "String", "AvrRadius": "Number"}


class ToolProperties:
    """The Act values of each tool's blocks, for one connection."""

    def __init__(self) -> None:
        self._act: dict[tuple[str, str, str], float] = {}

    def reset(self, tool: str) -> None:
        """The tool became active: its Act values return to their defaults."""
        for key in [k for k in self._act if k[0] == tool]:
            del self._act[key]

    def _split(self, path: list[str], method: str) -> tuple[str, str, str]:
        if len(path) not in (2, 3) or path[0] not in BLOCKS or path[1] not in BLOCKS[path[0]]:
            raise DmeError(BAD_PROPERTY, method)
        suffix = path[2] if len(path) == 3 else "Act"
        if suffix not in SUFFIXES:
            raise DmeError(BAD_PROPERTY, method)
        return path[0], path[1], suffix

    def get(self, tool: Tool | None, path: list[str], method: str) -> str:
        """The value text of Tool.<path>() for `tool` (None: no tool defined)."""
        if path in (["Name"], ["Id"]):  # a probe's name is its unique id in the library
            return f'"{tool.name if tool else "UnDefTool"}"'
        if tool is None:
            raise DmeError(TOOL_NOT_DEFINED, method)
        if path == ["AvrRadius"]:
            return number(tool.radius_mm)
        block, field, suffix = self._split(path, method)
        limits = BLOCKS[block][field]
        value = {
            "Max": limits.maximum,
            "Min": limits.minimum,
            "Def": limits.default,
            "Act": self._act.get((tool.name, block, field), limits.default),
        }[suffix]
        return number(value)

    def set(self, tool: Tool | None, path: list[str], value: float, method: str) -> DmeError | None:
        """Set an Act value; the warning 0504 when it had to be clamped."""
        if tool is None:
            raise DmeError(TOOL_NOT_DEFINED, method)
        if path and path[0] in TOOL_FIELDS:
            raise DmeError(BAD_ARGUMENT, method)  # the probe library's, not settable here
        block, field, suffix = self._split(path, method)
        if suffix != "Act":
            raise DmeError(BAD_ARGUMENT, method)
        limits = BLOCKS[block][field]
        clamped = min(max(value, limits.minimum), limits.maximum)
        self._act[(tool.name, block, field)] = clamped
        return None if clamped == value else DmeError(OUT_OF_RANGE, method)


def enumerate_properties(path: list[str], recursive: bool, method: str) -> list[str]:
    """EnumProp / EnumAllProp data lines: `"Name", "Type"`."""
    if not path:
        lines = [f'"{name}", "{kind}"' for name, kind in TOOL_FIELDS.items()]
        lines += [f'"{block}", "Property"' for block in BLOCKS]
        if recursive:
            lines += [f'"{block}.{line}' for block in BLOCKS for line in _block(block, True)]
        return lines
    if len(path) == 1 and path[0] in BLOCKS:
        return [f'"{line}' for line in _block(path[0], recursive)]
    raise DmeError(BAD_PROPERTY, method)


def _block(block: str, recursive: bool) -> list[str]:
    lines = [f'{field}", "Number"' for field in BLOCKS[block]]
    lines += [f'{field}", "Property"' for field in BLOCKS[block]]
    if recursive:
        lines += [
            f'{field}.{suffix}", "Number"'
            for field in BLOCKS[block]
            for suffix in ("Act", "Def", "Max", "Min")
        ]
    return lines
