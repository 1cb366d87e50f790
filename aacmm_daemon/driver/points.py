"""What the driver hands out: batches of compensated points, probe triggers and button edges.

Live points travel as `PointBatch` (one per read from the port, numpy arrays) so that the hot
path never builds a Python object per frame; a `Point` is made only when someone asks for one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True, slots=True)
class Point:
    """One compensated probe point: mm and degrees, device and host time."""

    seq: int
    device_time_us: int
    host_time: float
    counts: tuple[int, ...]
    q_deg: tuple[float, ...]
    x_mm: float
    y_mm: float
    z_mm: float
    parameter_set_id: int
    flags: int
    ijk: tuple[float, float, float] = (0.0, 0.0, 1.0)
    """Unit vector from the tip back along the probe's shank, base frame (kinematics.
    probe_axis). The compensation always sets it; the default serves producers of test points."""

    def to_dict(self) -> dict[str, Any]:
        """The JSON shape of GET /v1/points/latest (plus host_time, counts and flags)."""
        return {
            "x_mm": self.x_mm,
            "y_mm": self.y_mm,
            "z_mm": self.z_mm,
            "ijk": list(self.ijk),
            "q_deg": list(self.q_deg),
            "seq": self.seq,
            "device_time_us": self.device_time_us,
            "host_time": self.host_time,
            "parameter_set_id": self.parameter_set_id,
            "counts": list(self.counts),
            "flags": self.flags,
        }


def _frozen(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


@dataclass(frozen=True, slots=True)
class PointBatch:
    """Points computed from one read, all with the same parameter set; arrays are read-only."""

    parameter_set_id: int
    seq: np.ndarray
    device_time_us: np.ndarray
    host_time: np.ndarray
    counts: np.ndarray
    q_deg: np.ndarray
    xyz_mm: np.ndarray
    flags: np.ndarray
    ijk: np.ndarray = None  # type: ignore[assignment]
    """(N, 3) unit vectors from the tip back along the probe's shank, base frame. The
    compensation always gives them; a producer of test batches may leave them out (then every
    row is (0, 0, 1))."""

    def __post_init__(self) -> None:
        if self.ijk is None:
            object.__setattr__(self, "ijk", np.tile((0.0, 0.0, 1.0), (self.seq.shape[0], 1)))
        for name in (
            "seq",
            "device_time_us",
            "host_time",
            "counts",
            "q_deg",
            "xyz_mm",
            "flags",
            "ijk",
        ):
            _frozen(getattr(self, name))

    def __len__(self) -> int:
        return self.seq.shape[0]

    def __getitem__(self, index: slice) -> PointBatch:
        if not isinstance(index, slice):
            raise TypeError("a PointBatch is sliced with batch[i:j]; use batch.point(i) for one")
        return PointBatch(
            self.parameter_set_id,
            self.seq[index],
            self.device_time_us[index],
            self.host_time[index],
            self.counts[index],
            self.q_deg[index],
            self.xyz_mm[index],
            self.flags[index],
            self.ijk[index],
        )

    def point(self, i: int) -> Point:
        x, y, z = self.xyz_mm[i].tolist()
        i_, j_, k_ = self.ijk[i].tolist()
        return Point(
            seq=int(self.seq[i]),
            device_time_us=int(self.device_time_us[i]),
            host_time=float(self.host_time[i]),
            counts=tuple(self.counts[i].tolist()),
            q_deg=tuple(self.q_deg[i].tolist()),
            x_mm=x,
            y_mm=y,
            z_mm=z,
            parameter_set_id=self.parameter_set_id,
            flags=int(self.flags[i]),
            ijk=(i_, j_, k_),
        )

    def points(self) -> list[Point]:
        return [self.point(i) for i in range(len(self))]

    def to_dicts(self) -> list[dict[str, Any]]:
        """Point.to_dict() for every row, converting each array once (cheaper per point)."""
        xyz = self.xyz_mm.tolist()
        ps_id = self.parameter_set_id
        return [
            {
                "x_mm": p[0],
                "y_mm": p[1],
                "z_mm": p[2],
                "ijk": n,
                "q_deg": q,
                "seq": s,
                "device_time_us": t,
                "host_time": h,
                "parameter_set_id": ps_id,
                "counts": c,
                "flags": f,
            }
            for p, n, q, s, t, h, c, f in zip(
                xyz,
                self.ijk.tolist(),
                self.q_deg.tolist(),
                self.seq.tolist(),
                self.device_time_us.tolist(),
                self.host_time.tolist(),
                self.counts.tolist(),
                self.flags.tolist(),
                strict=True,
            )
        ]


@dataclass(frozen=True, slots=True)
class StoredAt:
    """Where the trigger sink put a trigger: its session and point (None: no session open)."""

    session_id: int | None
    point_id: int | None


@dataclass(frozen=True, slots=True)
class TriggerEvent:
    """A probe trigger: the point from the counts latched at the trigger instant.

    The boot is (``serial``, ``boot_id``). ``stored`` is what the trigger sink returned, set
    by the pipeline before anyone is told of the event (None without a sink)."""

    event_id: int
    boot_id: int
    point: Point
    replayed: bool
    serial: str = ""
    stored: StoredAt | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "event_id": self.event_id,
            "boot_id": self.boot_id,
            "serial": self.serial,
            "replayed": self.replayed,
            "point": self.point.to_dict(),
        }


@dataclass(frozen=True, slots=True)
class ButtonChange:
    """The arm's buttons changed: ``buttons`` is the new state, ``changed`` the mask."""

    device_time_us: int
    host_time: float
    buttons: int
    changed: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "device_time_us": self.device_time_us,
            "host_time": self.host_time,
            "buttons": self.buttons,
            "changed": self.changed,
        }
