"""Command lines of I++ DME 1.4.3 (section 6.1.4.2), parsed strictly and without I/O.

A line that breaks the grammar raises `SyntaxFault` with the spec's error number and the tag
the error response must carry: the line's own tag when it had a valid one, E0000 otherwise
(as the spec asks for an illegal tag).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from aacmm_daemon.ippdme.errors import ILLEGAL_CHARACTER, ILLEGAL_TAG, NO_SPACE, PROTOCOL_ERROR

MAX_LINE = 65536
SERVER_TAG = "E0000"

_TAG = re.compile(r"(?:\d{5}|E\d{4})")
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9]*(?:\.[A-Za-z][A-Za-z0-9]*)*")
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[Ee][+-]?\d{1,3})?")
_ETAG = re.compile(r"E\d{4}")
_MAX_DIGITS = 16


class SyntaxFault(Exception):
    """A line the grammar refuses: error `code`, to be reported with `tag`."""

    def __init__(self, code: int, tag: str, detail: str) -> None:
        super().__init__(detail)
        self.code = code
        self.tag = tag


@dataclass(frozen=True, slots=True)
class Text:
    """A quoted string argument."""

    value: str


@dataclass(frozen=True, slots=True)
class Enum:
    """A bare name argument (an enumerator such as MachineCsy)."""

    value: str


@dataclass(frozen=True, slots=True)
class EventTag:
    """An event tag argument (StopDaemon(E0553))."""

    value: str


@dataclass(frozen=True, slots=True)
class Property:
    """`Name(numbers)`: X(), Tool.PtMeasPar.Speed(100), Time(0.5)."""

    name: str
    values: tuple[float, ...]


Argument = Text | Enum | EventTag | Property | float


@dataclass(frozen=True, slots=True)
class Command:
    tag: str
    method: str
    args: tuple[Argument, ...]
    text: str
    """The line without its tag, for the F3 field of error responses."""

    @property
    def is_event(self) -> bool:
        return self.tag.startswith("E")


class _Cursor:
    def __init__(self, text: str, tag: str) -> None:
        self.text = text
        self.pos = 0
        self.tag = tag

    def fail(self, detail: str) -> SyntaxFault:
        return SyntaxFault(PROTOCOL_ERROR, self.tag, f"column {self.pos + 7}: {detail}")

    def spaces(self) -> None:
        while self.pos < len(self.text) and self.text[self.pos] == " ":
            self.pos += 1

    def peek(self) -> str:
        return self.text[self.pos] if self.pos < len(self.text) else ""

    def expect(self, char: str) -> None:
        if self.peek() != char:
            raise self.fail(f"expected {char!r}")
        self.pos += 1

    def match(self, pattern: re.Pattern[str]) -> str | None:
        found = pattern.match(self.text, self.pos)
        if found is None:
            return None
        self.pos = found.end()
        return found.group()


def _number(text: str, cursor: _Cursor) -> float:
    mantissa = re.split(r"[Ee]", text)[0]
    if sum(c.isdigit() for c in mantissa) > _MAX_DIGITS:
        raise cursor.fail(f"the number {text} has more than {_MAX_DIGITS} digits")
    return float(text)


def _argument(cursor: _Cursor) -> Argument:
    char = cursor.peek()
    if char == '"':
        end = cursor.text.find('"', cursor.pos + 1)
        if end < 0:
            raise cursor.fail("unterminated string")
        if end == cursor.pos + 1:
            raise cursor.fail("empty string")
        value = cursor.text[cursor.pos + 1 : end]
        cursor.pos = end + 1
        return Text(value)
    if char in "+-." or char.isdigit():
        text = cursor.match(_NUMBER)
        if text is None:
            raise cursor.fail("malformed number")
        return _number(text, cursor)
    name = cursor.match(_NAME)
    if name is None:
        raise cursor.fail("expected an argument")
    start = cursor.pos
    cursor.spaces()
    if cursor.peek() != "(":
        cursor.pos = start
        if "." in name:
            raise cursor.fail(f"{name} needs parentheses")
        return EventTag(name) if _ETAG.fullmatch(name) else Enum(name)
    cursor.pos += 1
    cursor.spaces()
    values: list[float] = []
    if cursor.peek() != ")":
        while True:
            text = cursor.match(_NUMBER)
            if text is None:
                raise cursor.fail(f"{name}() takes numbers only")
            values.append(_number(text, cursor))
            cursor.spaces()
            if cursor.peek() != ",":
                break
            cursor.pos += 1
            cursor.spaces()
    cursor.expect(")")
    return Property(name, tuple(values))


def _check_characters(line: str, tag: str) -> None:
    for column, char in enumerate(line, 1):
        if not " " <= char <= "~":
            raise SyntaxFault(
                ILLEGAL_CHARACTER, tag, f"character {ord(char)} at column {column} is not allowed"
            )


def parse_command(line: str) -> Command:
    """One CommandLine without its CR LF."""
    if len(line) > MAX_LINE:
        raise SyntaxFault(PROTOCOL_ERROR, SERVER_TAG, f"line longer than {MAX_LINE} characters")
    tag = line[:5]
    if not _TAG.fullmatch(tag) or tag in ("00000", SERVER_TAG):
        _check_characters(line, SERVER_TAG)
        raise SyntaxFault(ILLEGAL_TAG, SERVER_TAG, f"{tag!r} is not a tag")
    _check_characters(line, tag)
    if line[5:6] != " ":
        raise SyntaxFault(NO_SPACE, tag, "column 6 must be a space")
    body = line[6:]
    cursor = _Cursor(body, tag)
    method = cursor.match(_NAME)  # dotted: the vendor extensions of 9.1 (CZ.Foo(), XX.Bar())
    if method is None:
        raise cursor.fail("expected a method name")
    cursor.spaces()
    cursor.expect("(")
    cursor.spaces()
    args: list[Argument] = []
    if cursor.peek() != ")":
        while True:
            args.append(_argument(cursor))
            cursor.spaces()
            if cursor.peek() != ",":
                break
            cursor.pos += 1
            cursor.spaces()
    cursor.expect(")")
    if cursor.pos != len(body):
        raise cursor.fail("characters after the closing parenthesis")
    if tag.startswith("E") != method.endswith("E"):  # fast-queue methods end with E (4.1)
        kind = "an event" if method.endswith("E") else "a command"
        raise SyntaxFault(ILLEGAL_TAG, SERVER_TAG, f"{method} needs {kind} tag, not {tag}")
    return Command(tag, method, tuple(args), body)
