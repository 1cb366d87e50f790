"""Reading the files a technician hands the CLI: joint angles, observations, parameter sets.

File problems are reported with the line (CSV) or the JSON path of the offending entry, so a
technician can open the file and fix that one place.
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
from aacmm_daemon.kinematics.parameters import ParameterSet

JOINT_COLUMNS = tuple(f"q{i}_deg" for i in range(1, 7))
POINT_COLUMNS = ("x_mm", "y_mm", "z_mm")
OBSERVATION_COLUMNS = JOINT_COLUMNS + POINT_COLUMNS
UNCERTAINTY_COLUMN = "uncertainty_mm"


class ObservationFileError(ValueError):
    """A joints or observations file that cannot be read as INTERFACES.md describes it."""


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


def _document(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ObservationFileError(f"{path}: not valid JSON ({exc})") from None


def read_parameter_set(path: str | Path) -> ParameterSet:
    """A parameter-set JSON file; OSError and ParameterSetError (a ValueError) escape."""
    return ParameterSet.from_json(Path(path).read_text(encoding="utf-8"))


def read_joints(path: str | Path) -> np.ndarray:
    """(N, 6) joint angles in degrees from a CSV with q1_deg..q6_deg columns."""
    return parse_csv(Path(path).read_text(encoding="utf-8"), JOINT_COLUMNS, str(path))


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
        observations = ObservationSet.from_dict(_document(file), str(file))
    else:
        text = file.read_text(encoding="utf-8")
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
    observations = ObservationSet.from_dict(_document(file), str(file))
    if observations.kinds != ("fixed_points",) or len(observations.fixed_points) != 1:
        found = observations.describe()
        raise ObservationFileError(
            f"{file}: probe compensation needs exactly one fixed point (one cone touched in "
            f"several articulations) and nothing else; this file has {found}"
        )
    return observations.fixed_points[0]
