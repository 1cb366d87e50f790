"""A fake machine and the spec's response grammar (6.1.4.2), written from the spec, for
checking every line the server sends."""

from __future__ import annotations

import re

from aacmm_daemon.ippdme import Hit, Tool

_S = " *"
_NUM = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[Ee][+-]?\d{1,3})?"
_STR = r'"[ !#-~]+"'
_NAME = r"[A-Za-z][A-Za-z0-9]*(?:\.[A-Za-z][A-Za-z0-9]*)*"
_BASIC = r"[A-Za-z][A-Za-z0-9]*"
_TAG = r"(?:(?!00000)\d{5}|E\d{4})"
_PROP = rf"{_NAME}{_S}\({_S}(?:(?:{_NUM}|{_STR})(?:{_S},{_S}(?:{_NUM}|{_STR}))*)?{_S}\)"
_ARG = rf"(?:{_STR}|{_NUM}|{_PROP}|E\d{{4}}|{_BASIC})"
_METHOD = rf"{_BASIC}{_S}\({_S}(?:{_ARG}(?:{_S},{_S}{_ARG})*)?{_S}\)"
_DATA = (
    rf"(?:{_NUM}(?:{_S},{_S}{_NUM})*|{_STR}{_S},{_S}{_STR}|{_STR}|{_METHOD}"
    rf"|{_PROP}(?:{_S},{_S}{_PROP})*)"
)
_ERROR = rf"Error{_S}\({_S}\d{_S},{_S}\d{{4}}{_S},{_S}{_STR}{_S},{_S}{_STR}{_S}\)"
RESPONSE = re.compile(rf"{_TAG} (?:&|%|# {_DATA}|! {_ERROR})")
"""Tool.Name("x") and a lone "string" (EnumTools, GetErrorInfo) are allowed as in the spec's
examples and the NIST response parser, beside the production rules."""


def assert_well_formed(lines: list[str]) -> None:
    for line in lines:
        assert RESPONSE.fullmatch(line), f"not a well-formed I++ response: {line!r}"


class FakeMachine:
    def __init__(self) -> None:
        self.library = [Tool("ball3", 1.5), Tool("ball6", 3.0)]
        self.active = self.library[0]
        self.hit: Hit | None = Hit((100.0, 200.0, 300.0), (0.0, 0.0, 1.0))

    def tools(self) -> list[Tool]:
        return list(self.library)

    def active_tool(self) -> Tool | None:
        return self.active

    def change_tool(self, name: str) -> Tool:
        for tool in self.library:
            if tool.name == name:
                self.active = tool
                return tool
        raise KeyError(name)

    def position(self) -> Hit | None:
        return self.hit
