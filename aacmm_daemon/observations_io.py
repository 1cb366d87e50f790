"""Reading the files a technician hands the CLI: joint angles, observations, parameter sets.

File problems are reported with the file's name and the line (CSV), the line and column (a JSON
syntax error) or the JSON path of the offending entry, so a technician can open the file and
fix that one place. A file that cannot be read at all is named with the reason.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from aacmm_daemon.kinematics.artefacts import FixedPointObservation
from aacmm_daemon.kinematics.observation_set import ObservationSet, ReferencePointTable
from aacmm_daemon.kinematics.parameters import ParameterSet, ParameterSetError

JOINT_COLUMNS = tuple(f"q{i}_deg" for i in range(1, 7))
POINT_COLUMNS = ("x_mm", "y_mm", "z_mm")
OBSERVATION_COLUMNS = JOINT_COLUMNS + POINT_COLUMNS
UNCERTAINTY_COLUMN = "uncertainty_mm"


class ObservationFileError(ValueError):
    """A joints, observations or parameter file that cannot be read as docs/interfaces.md
    describes it; the message names the file."""


def _number(text: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ObservationFileError(f"{where}: {text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise ObservationFileError(f"{where}: {text.strip()!r} is not a finite number")
    return value


def parse_csv(text: str, required: Sequence[str], source: str = "CSV") -> np.ndarray:
    """The `required` columns (by header name, any order, others ignored) as an (N, k) array."""
    rows = csv.reader(io.StringIO(text.removeprefix("\ufeff")))
    header: list[str] | None = None
    index: list[int] = []
    values: list[list[float]] = []
    for row in rows:
        line = rows.line_num
        if not any(cell.strip() for cell in row):
            continue
        if header is None:
            header = [cell.strip() for cell in row]
            missing = [c for c in required if c not in header]
            repeated = sorted({c for c in header if header.count(c) > 1})
            if missing or repeated:
                problem = (
                    f"missing {', '.join(missing)}"
                    if missing
                    else f"repeated {', '.join(repeated)}"
                )
                raise ObservationFileError(
                    f"{source}, line {line}: the header must name the columns "
                    f"{','.join(required)} ({problem}; found {','.join(header)})"
                )
            index = [header.index(c) for c in required]
            continue
        if len(row) != len(header):
            raise ObservationFileError(
                f"{source}, line {line}: expected {len(header)} values as in the header, "
                f"found {len(row)}"
            )
        values.append(
            [_number(row[i], f"{source}, line {line}, column {header[i]}") for i in index]
        )
    if header is None:
        raise ObservationFileError(f"{source}: the file is empty (expected a header line)")
    if not values:
        raise ObservationFileError(f"{source}: there are no data lines after the header")
    return np.array(values, dtype=float)


def _text(path: Path, what: str) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ObservationFileError(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ObservationFileError(
            f"{what} {path}: not UTF-8 text ({exc.reason} at byte {exc.start})"
        ) from None


def _document(path: Path, what: str) -> Any:
    try:
        return json.loads(_text(path, what))
    except json.JSONDecodeError as exc:
        raise ObservationFileError(
            f"{what} {path}, line {exc.lineno}, column {exc.colno}: not valid JSON ({exc.msg})"
        ) from None


def read_parameter_set(path: str | Path) -> ParameterSet:
    """A parameter-set JSON file; every problem is an ObservationFileError naming the file."""
    file = Path(path)
    document = _document(file, "parameter file")
    try:
        return ParameterSet.from_dict(document)
    except ParameterSetError as exc:
        raise ObservationFileError(f"parameter file {file}: {exc}") from None


def read_joints(path: str | Path) -> np.ndarray:
    """(N, 6) joint angles in degrees from a CSV with q1_deg..q6_deg columns."""
    file = Path(path)
    return parse_csv(_text(file, "joints file"), JOINT_COLUMNS, str(file))


def _header(text: str) -> list[str]:
    for row in csv.reader(io.StringIO(text.removeprefix("\ufeff"))):
        if any(cell.strip() for cell in row):
            return [cell.strip() for cell in row]
    return []


def read_observations(path: str | Path, reference_mm: float | None = None) -> ObservationSet:
    """An observation set from its JSON (`.json`) or from an observations CSV (reference points).

    A CSV may carry an `uncertainty_mm` column: each reference point's standard uncertainty.
    `reference_mm` states the reference instrument's uncertainty for every point that does not
    state its own (it replaces the JSON's `uncertainty_mm.reference`).
    """
    file = Path(path)
    if file.suffix.lower() == ".json":
        observations = ObservationSet.from_dict(_document(file, "observation set"), str(file))
    else:
        text = _text(file, "observations file")
        columns = OBSERVATION_COLUMNS
        if UNCERTAINTY_COLUMN in _header(text):
            columns = (*OBSERVATION_COLUMNS, UNCERTAINTY_COLUMN)
        table = parse_csv(text, columns, str(file))
        spread = table[:, 9] if table.shape[1] > 9 else np.array(math.nan)
        observations = ObservationSet(
            reference_points=ReferencePointTable(table[:, :6], table[:, 6:9], spread)
        )
    if reference_mm is None:
        return observations
    return replace(
        observations, uncertainty_mm={**observations.uncertainty_mm, "reference": reference_mm}
    )


def read_cone(path: str | Path) -> FixedPointObservation:
    """The one cone of a probe compensation: a joints CSV, or an observation set whose only
    observation is one fixed point."""
    file = Path(path)
    if file.suffix.lower() != ".json":
        return FixedPointObservation("cone", read_joints(file))
    observations = ObservationSet.from_dict(_document(file, "observation set"), str(file))
    if observations.kinds != ("fixed_points",) or len(observations.fixed_points) != 1:
        found = observations.describe()
        raise ObservationFileError(
            f"{file}: probe compensation needs exactly one fixed point (one cone touched in "
            f"several articulations) and nothing else; this file has {found}"
        )
    return observations.fixed_points[0]
