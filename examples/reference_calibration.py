"""The paper's procedure against a running daemon in emulator mode, with nothing but the stdlib.

Start the daemon first (`aacmm-daemon serve --emulator`), then run this script. It captures
50 poses with reference coordinates (the emulator's truth stands in for a laser tracker),
100 more for validation, calibrates, activates the result and measures fresh poses.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import time
import urllib.request
from typing import Any


class Client:
    """A tiny JSON-over-HTTP client: urllib is enough for a walkthrough."""

    def __init__(self, base: str) -> None:
        self.base = base.rstrip("/")
        token = os.environ.get("AACMM_API_TOKEN")
        self.headers = {"Content-Type": "application/json"}
        if token:
            self.headers["Authorization"] = f"Bearer {token}"

    def call(self, method: str, path: str, body: Any = None) -> Any:
        data = None if body is None else json.dumps(body).encode()
        request = urllib.request.Request(
            self.base + path, data=data, method=method, headers=self.headers
        )
        with urllib.request.urlopen(request, timeout=30) as response:
            return json.loads(response.read())


def hold(client: Client, q_deg: list[float]) -> None:
    """Move the emulated arm and wait until the daemon has a point at the new pose."""
    client.call("POST", "/v1/emulator/pose", {"q_deg": q_deg})
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        latest = client.call("GET", "/v1/points/latest")
        gap = max(
            abs((a - b + 180.0) % 360.0 - 180.0)
            for a, b in zip(latest["q_deg"], q_deg, strict=True)
        )
        if gap < 1e-4:
            return
        time.sleep(0.002)
    raise RuntimeError(f"the arm did not reach {q_deg}")


def capture_session(client: Client, name: str, poses: list[list[float]]) -> int:
    session = client.call("POST", "/v1/sessions", {"name": name, "kind": "reference"})
    for q_deg in poses:
        hold(client, q_deg)
        truth = client.call("GET", "/v1/emulator/truth")
        reference = [truth["x_mm"], truth["y_mm"], truth["z_mm"]]
        client.call("POST", f"/v1/sessions/{session['id']}/points", {"reference_mm": reference})
    client.call("POST", f"/v1/sessions/{session['id']}/close")
    return int(session["id"])


def max_error_mm(client: Client, poses: list[list[float]]) -> float:
    worst = 0.0
    for q_deg in poses:
        hold(client, q_deg)
        point = client.call("GET", "/v1/points/latest")
        truth = client.call("GET", "/v1/emulator/truth")
        error = math.dist(
            (point["x_mm"], point["y_mm"], point["z_mm"]),
            (truth["x_mm"], truth["y_mm"], truth["z_mm"]),
        )
        worst = max(worst, error)
    return worst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--url", default="http://127.0.0.1:8780")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--poses", type=int, default=50, help="identification poses (paper: 50)")
    parser.add_argument(
        "--validation-poses", type=int, default=100, help="validation poses (paper: 100)"
    )
    parser.add_argument("--check-poses", type=int, default=20, help="fresh poses measured")
    args = parser.parse_args()
    client = Client(args.url)
    rng = random.Random(args.seed)

    def poses(count: int) -> list[list[float]]:
        return [[rng.uniform(-180.0, 180.0) for _ in range(6)] for _ in range(count)]

    identification = poses(args.poses)
    validation, fresh = poses(args.validation_poses), poses(args.check_poses)
    print(f"max error before calibration: {max_error_mm(client, fresh):.4f} mm")
    session = capture_session(client, "identification", identification)
    check = capture_session(client, "validation", validation)
    report = client.call(
        "POST", "/v1/calibrations", {"session_id": session, "validation_session_id": check}
    )
    print(f"calibration {report['id']}: rank {report['rank']}, fixed {report['fixed']}")
    for label in ("before", "after"):
        stats = report["validation"][label]["distance"]
        print(f"  validation {label}: max {stats['max_mm']:.6f} mm, rms {stats['rms_mm']:.6f} mm")
    client.call("POST", f"/v1/calibrations/{report['id']}/activate")
    print(f"max error after calibration: {max_error_mm(client, fresh):.6f} mm")


if __name__ == "__main__":
    main()
