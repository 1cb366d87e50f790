"""On-site procedures for the emulated arm: the joint angles a technician's hand would produce.

Seating the probe in a cone, touching both ends of a length bar or points on a sphere are found
by inverse kinematics on the arm's TRUE geometry, so the emulator (`EmulatedArm.play_poses`)
reports exactly what a real arm with that geometry would. A `Scenario` holds the joint angles
with the artefact definitions and converts to the observation-set JSON of docs/interfaces.md, so a
benchmark can feed it straight to calibration. Seating noise is opt-in: a few µm of seeded
Gaussian scatter of the true probe position, applied before the pose is solved.
"""

from aacmm_daemon.emulator.scenarios.artefacts import (
    FixedPoint,
    LengthBar,
    Scenario,
    SphereTouches,
)
from aacmm_daemon.emulator.scenarios.layouts import (
    BAR_CENTERS_MM,
    BAR_DIRECTIONS_LOCAL,
    ONSITE_CONES_MM,
    length_layout,
    location_layout,
    onsite_layout,
    spat_layout,
    sphere_layout,
)
from aacmm_daemon.emulator.scenarios.touches import (
    BALL_DIAMETER_MM,
    CONE_APPROACH,
    SPHERE_DIAMETER_MM,
    cone_seat,
    hemisphere_directions,
    length_bar,
    sphere_points,
)

__all__ = [
    "BALL_DIAMETER_MM",
    "BAR_CENTERS_MM",
    "BAR_DIRECTIONS_LOCAL",
    "CONE_APPROACH",
    "ONSITE_CONES_MM",
    "SPHERE_DIAMETER_MM",
    "FixedPoint",
    "LengthBar",
    "Scenario",
    "SphereTouches",
    "cone_seat",
    "hemisphere_directions",
    "length_bar",
    "length_layout",
    "location_layout",
    "onsite_layout",
    "spat_layout",
    "sphere_layout",
    "sphere_points",
]
