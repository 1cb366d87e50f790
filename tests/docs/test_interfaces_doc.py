"""docs/interfaces.md documents every HTTP route and every CLI command and option that exists.

Routes come from the OpenAPI schema of a real daemon in emulator mode (so the emulator routes
are in it) plus the WebSocket routes, which OpenAPI cannot describe. A route counts as
documented when the reference names it as `METHOD /path` (as in its Routes table), with the
path written as in the schema (`/v1/sessions/{session_id}`). A command counts as documented
when it has its own heading (### `aacmm-daemon serve`, #### `aacmm-daemon verify spat`), and an
option when it is written as `--option` inside that command's section. A setting counts when
its key (`http_port`, `emulator.seed`) is written in the Configuration section. The failure
lists what is missing and where it belongs.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.routing import APIWebSocketRoute

import aacmm_daemon.api.routes as route_package
from aacmm_daemon.cli import build_parser
from aacmm_daemon.settings import EmulatorSettings, Settings

REFERENCE = Path(__file__).resolve().parents[2] / "docs" / "interfaces.md"
METHODS = ("get", "post", "put", "patch", "delete")
HEADING = re.compile(r"^(?P<level>#{1,6})\s+(?P<title>.*?)\s*$")


def reference() -> str:
    return REFERENCE.read_text(encoding="utf-8")


def sections(text: str) -> dict[str, str]:
    """Each heading's title -> its text up to the next heading of the same or a higher level."""
    lines = text.splitlines()
    found: dict[str, str] = {}
    headings = [(i, HEADING.match(line)) for i, line in enumerate(lines)]
    marks = [(i, len(m["level"]), m["title"]) for i, m in headings if m is not None]
    for position, (start, level, title) in enumerate(marks):
        end = next((i for i, lvl, _ in marks[position + 1 :] if lvl <= level), len(lines))
        found[title] = "\n".join(lines[start + 1 : end])
    return found


def websocket_routes() -> set[tuple[str, str]]:
    routes: set[tuple[str, str]] = set()
    for info in pkgutil.iter_modules(route_package.__path__):
        module = importlib.import_module(f"{route_package.__name__}.{info.name}")
        router = getattr(module, "router", None)
        for route in getattr(router, "routes", []):
            if isinstance(route, APIWebSocketRoute):
                routes.add(("WS", route.path))
    return routes


def schema_routes(schema: dict[str, Any]) -> set[tuple[str, str]]:
    return {
        (method.upper(), path)
        for path, item in schema["paths"].items()
        for method in item
        if method in METHODS
    }


def documented_route(text: str, method: str, path: str) -> bool:
    return re.search(re.escape(f"`{method} {path}") + r"[`?]", text) is not None


def commands(
    parser: argparse.ArgumentParser, prefix: str = "aacmm-daemon"
) -> Iterator[tuple[str, list[str]]]:
    """(`aacmm-daemon serve`, its long options) for every command and sub-command."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                command = f"{prefix} {name}"
                options = [
                    option
                    for sub_action in sub._actions
                    for option in sub_action.option_strings
                    if option.startswith("--") and option != "--help"
                ]
                yield command, options
                yield from commands(sub, command)


@pytest.fixture(scope="module")
def openapi(emulated: Any) -> dict[str, Any]:
    with emulated.client() as http:
        response = http.get("/openapi.json")
    assert response.status_code == 200
    return response.json()


def test_every_route_is_documented(openapi: dict[str, Any]) -> None:
    text = reference()
    routes = schema_routes(openapi) | websocket_routes()
    assert len(routes) > 30 and ("WS", "/v1/points/stream") in routes
    missing = sorted(
        (path, method) for method, path in routes if not documented_route(text, method, path)
    )
    assert not missing, (
        "docs/interfaces.md does not document these routes; add a row `METHOD /path` to the "
        "Routes table under 'HTTP API' (and a request/response example in its area):\n"
        + "\n".join(f"  `{method} {path}`" for path, method in missing)
    )


def test_every_command_and_option_is_documented() -> None:
    titles = sections(reference())
    by_command = {title.strip("` "): body for title, body in titles.items()}
    missing: list[str] = []
    found = list(commands(build_parser()))
    assert {"aacmm-daemon serve", "aacmm-daemon verify spat"} <= {c for c, _ in found}
    for command, options in found:
        body = by_command.get(command)
        if body is None:
            missing.append(f"  {command}: no heading `{command}` under 'Command line'")
            continue
        for option in options:
            if re.search(re.escape(f"`{option}") + r"[` =]", body) is None:
                missing.append(f"  {command}: option {option} (write `{option}` in its section)")
    assert not missing, "docs/interfaces.md does not document:\n" + "\n".join(missing)


def test_every_setting_is_documented() -> None:
    section = sections(reference())["Configuration"]
    keys = [name for name in Settings.model_fields if name != "emulator"]
    keys += [f"emulator.{name}" for name in EmulatorSettings.model_fields]
    missing = [key for key in keys if f"`{key}`" not in section]
    assert not missing, (
        "docs/interfaces.md does not document these settings; add a row (key, environment "
        "variable, default, meaning) to the table under 'Configuration':\n"
        + "\n".join(f"  `{key}`" for key in missing)
    )


def test_the_checks_see_what_is_missing() -> None:
    text = "## A\n### `aacmm-daemon fk`\n`--joints Q.csv`\n## B\n`GET /v1/x/{id}` and `WS /v1/s`\n"
    assert sections(text)["`aacmm-daemon fk`"] == "`--joints Q.csv`"
    assert documented_route(text, "GET", "/v1/x/{id}")
    assert documented_route(text, "WS", "/v1/s")
    assert not documented_route(text, "GET", "/v1/x")
    assert not documented_route(text, "POST", "/v1/x/{id}")
