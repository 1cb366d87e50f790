"""How the console writes a figure (the rule of `js/format.js`), so tests can compare the
screen with the API's numbers exactly."""

from __future__ import annotations

DIGITS = 4


def number(value: float | None, digits: int = DIGITS) -> str:
    if value is None:
        return "—"
    if value != 0 and abs(value) < 10 ** -(digits - 1):
        mantissa, exponent = f"{value:.2e}".split("e")
        return f"{mantissa}e{int(exponent):+d}"
    text = f"{value:.{digits}f}"
    return text.removeprefix("-") if float(text) == 0 else text


def mm(value: float | None, digits: int = DIGITS) -> str:
    text = number(value, digits)
    return text if text == "—" else f"{text} mm"
