"""The command grammar of I++ DME 1.4.3, 6.1.4.2: what parses, and the error for what does not."""

from __future__ import annotations

import pytest

from aacmm_daemon.ippdme.syntax import (
    Enum,
    EventTag,
    Property,
    SyntaxFault,
    Text,
    parse_command,
)


def test_the_argument_kinds_of_the_grammar() -> None:
    command = parse_command(
        '00012 M ( "a b", -1.5e-3 , X(), Tool.PtMeasPar.Speed( 10, .5 ), E0553, PartCsy )'
    )
    assert command.tag == "00012" and command.method == "M"
    assert command.args == (
        Text("a b"),
        -1.5e-3,
        Property("X", ()),
        Property("Tool.PtMeasPar.Speed", (10.0, 0.5)),
        EventTag("E0553"),
        Enum("PartCsy"),
    )


@pytest.mark.parametrize(
    ("line", "code", "tag"),
    [
        ("", 1, "E0000"),
        ("0001 Home()", 1, "E0000"),
        ("00000 Home()", 1, "E0000"),
        ("E0000 AbortE()", 1, "E0000"),
        ("A4711 Home()", 1, "E0000"),
        ("E0001 Home()", 1, "E0000"),  # only event commands take an event tag
        ("00001Home()", 2, "00001"),
        ("00001 Home()\n", 7, "00001"),
        ("00001 Ho\x7fme()", 7, "00001"),
        ("00001 Home() ", 8, "00001"),  # no space after the closing parenthesis
        ("00001 Home(", 8, "00001"),
        ("00001 Home)", 8, "00001"),
        ("00001 Get(X(), )", 8, "00001"),
        ('00001 ChangeTool("a)', 8, "00001"),
        ('00001 ChangeTool("")', 8, "00001"),
        ("00001 GoTo(X(1e1234))", 8, "00001"),
        ("00001 GoTo(X(12345678901234567))", 8, "00001"),
        ("00001 GoTo(X(1.2.3))", 8, "00001"),
        ("00001 GoTo(X(a))", 8, "00001"),
        ("00001 Get(Tool.Name)", 8, "00001"),
        ("00001 Get(X() Y())", 8, "00001"),
        ("00001 1Home()", 8, "00001"),
        ("00001  Home()", 8, "00001"),
    ],
)
def test_malformed_lines_get_the_spec_error(line: str, code: int, tag: str) -> None:
    with pytest.raises(SyntaxFault) as fault:
        parse_command(line)
    assert (fault.value.code, fault.value.tag) == (code, tag)


def test_event_methods_need_event_tags() -> None:
    assert parse_command("E0003 GetErrStatusE()").is_event
    with pytest.raises(SyntaxFault) as fault:
        parse_command("00003 AbortE()")
    assert (fault.value.code, fault.value.tag) == (1, "E0000")
