"""The README's shell examples run, in order, on a fresh daemon; so do the scripts in examples/.

A failing block's message gives its line in README.md, its output and the daemon's log.
"""

from __future__ import annotations

import shutil
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from readme_harness import (
    ROOT,
    Block,
    DaemonProcess,
    blocks,
    fresh_daemon,
    run_block,
    scratch_directory,
    shell_blocks,
)

needs_curl_and_jq = pytest.mark.skipif(
    shutil.which("curl") is None or shutil.which("jq") is None,
    reason="the README's examples use curl and jq (apt-get install curl jq)",
)

BLOCKS = shell_blocks()
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))
EXAMPLE_OPTIONS = {
    "reference_calibration.py": "--poses 30 --validation-poses 30 --check-poses 10",
}
"""Fewer poses than the paper's procedure, to keep the suite short; the same code runs."""


@pytest.fixture(scope="module")
def readme_daemon(tmp_path_factory: pytest.TempPathFactory) -> Iterator[DaemonProcess]:
    with fresh_daemon(tmp_path_factory.mktemp("readme") / "data") as daemon:
        yield daemon


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return scratch_directory(tmp_path_factory.mktemp("readme-work"))


def test_the_readme_has_examples_to_run() -> None:
    assert len(BLOCKS) >= 5
    assert any(block.skip_reason is None for block in BLOCKS)


@needs_curl_and_jq
@pytest.mark.parametrize("block", BLOCKS, ids=[block.label() for block in BLOCKS])
def test_readme_block(block: Block, readme_daemon: DaemonProcess, workdir: Path) -> None:
    if block.skip_reason is not None:
        pytest.skip(f"README.md:{block.line}: {block.skip_reason}")
    outcome = run_block(block, readme_daemon.url, workdir)
    problem = outcome.problem()
    assert problem is None, (
        f"README.md:{block.line}: {problem}\n--- block ---\n{block.code}--- output ---\n"
        f"{outcome.output}\n--- daemon log (last lines) ---\n{readme_daemon.tail()}"
    )


def test_the_daemon_says_where_to_open_the_console_and_the_docs(
    readme_daemon: DaemonProcess,
) -> None:
    url = readme_daemon.url
    line = next(line for line in readme_daemon.log if "API listening on" in line)
    assert f"console: {url}/," in line and f"API docs: {url}/docs" in line, line


@pytest.mark.parametrize("script", EXAMPLES, ids=[script.name for script in EXAMPLES])
def test_example_script(script: Path, tmp_path: Path) -> None:
    """Each example against its own fresh daemon (an example may change the active set)."""
    options = EXAMPLE_OPTIONS.get(script.name, "")
    command = f'"{sys.executable}" "{script}" --url "$AACMM_URL" {options}\n'
    with fresh_daemon(tmp_path / "data") as daemon:
        outcome = run_block(Block("sh", 0, command), daemon.url, tmp_path)
    assert outcome.problem() is None, f"{script.name}:\n{outcome.output}\n{daemon.tail()}"
    if script.name == "reference_calibration.py":
        after = outcome.output.rsplit("max error after calibration:", 1)[-1].split()[0]
        assert float(after) < 0.01, outcome.output  # mm: the encoder's resolution, not 5 mm


def test_markers_and_languages_are_read() -> None:
    text = (
        "<!-- needs-arm -->\n```sh\necho arm\n```\n\n<!-- skip: starts the daemon -->\n"
        "```bash\nexit 1\n```\n```text\nnot run\n```\n```sh\necho ok\n```\n"
    )
    found = blocks(text)
    assert [(b.language, b.line, b.skip_reason) for b in found] == [
        ("sh", 3, "needs a real arm"),
        ("bash", 8, "starts the daemon"),
        ("text", 11, None),
        ("sh", 14, None),
    ]
    assert [b.runs for b in found] == [True, True, False, True]
