"""Seeded arms with the error-model blocks, for tests, benchmarks and the emulator's truth.

Magnitudes are those of the arms this class of daemon serves: encoder harmonics of a few to
tens of arc-seconds, link masses of a portable arm (about 6 kg in all, a 0.3 kg probe),
hinge compliance of tens of µrad per N·m, carbon-fibre tubes between aluminium joints.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from aacmm_daemon.kinematics.error_model import (
    HARMONIC_NAMES,
    JOINTS,
    MATERIALS_PPM_PER_K,
    Compliance,
    Thermal,
)
from aacmm_daemon.kinematics.parameters import ParameterSet
from aacmm_daemon.kinematics.thermal import at_uniform

ARCSEC_DEG = 1.0 / 3600.0
LINK_MASSES_KG = (2.0, 1.5, 1.2, 0.8, 0.5, 0.3)
PROBE_MASS_KG = 0.3
CARBON_ARM = ("aluminium", "aluminium", "carbon_fibre", "aluminium", "carbon_fibre", "aluminium")


def thermal_block(links: tuple[str, ...] = CARBON_ARM, probe: str = "steel") -> Thermal:
    """CTEs of the links (materials of MATERIALS_PPM_PER_K) and the probe, at reference."""
    return Thermal(tuple(MATERIALS_PPM_PER_K[m] for m in (*links, probe)))


def compliance_block(k_urad_per_nm: float | tuple[float, ...] = 0.0) -> Compliance:
    k = (k_urad_per_nm,) * JOINTS if isinstance(k_urad_per_nm, float | int) else k_urad_per_nm
    return Compliance(tuple(float(v) for v in k), LINK_MASSES_KG, PROBE_MASS_KG)


def with_errors(
    parameters: ParameterSet,
    *,
    seed: int,
    harmonics_arcsec: float = 0.0,
    compliance_urad_per_nm: float | None = None,
    thermal: Thermal | None = None,
    excess_k: float = 0.0,
) -> ParameterSet:
    """`parameters` with harmonics of the given size (every coefficient ± that, signs seeded),
    compliance of every joint, and the thermal block at reference + `excess_k`."""
    arm = parameters
    if harmonics_arcsec:
        rng = np.random.default_rng(seed)
        signs = rng.choice([-1.0, 1.0], len(HARMONIC_NAMES))
        values = dict(zip(HARMONIC_NAMES, signs * harmonics_arcsec * ARCSEC_DEG, strict=True))
        arm = arm.with_blocks(("harmonics",)).with_values(values)
    if compliance_urad_per_nm is not None:
        arm = replace(
            arm, terms=replace(arm.terms, compliance=compliance_block(compliance_urad_per_nm))
        )
    if thermal is not None:
        arm = replace(arm, terms=replace(arm.terms, thermal=thermal))
        arm = at_uniform(arm, thermal.reference_c + excess_k)
    return arm
