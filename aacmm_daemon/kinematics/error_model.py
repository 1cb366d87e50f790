"""Error terms beyond the DH geometry: encoder harmonics, joint compliance, thermal expansion.

A parameter set keeps `"model": "dh"` and may carry three optional blocks. Each block adds
named parameters that the identification treats like the 27 DH ones (free, fixed with a reason,
with an uncertainty); a set without any block is exactly the DH model of before.

Harmonics (`h{j}_c1`, `h{j}_s1`, `h{j}_c2`, `h{j}_s2`, degrees): the eccentricity and
ellipticity of joint j's encoder disc make its reading wrong by a periodic function of the
reading itself. With q the encoder angle, the true joint angle is

    q_true = q + c1 cos q + s1 sin q + c2 cos 2q + s2 sin 2q

(the constant term is theta_j). Each column of the Jacobian is theta_j's column times one basis
function of q_j, so the cost is one extra sin/cos pair per joint.

Compliance (`k{j}`, µrad per N·m): a joint j of finite stiffness turns by k_j M_j under the
gravity moment M_j of everything outboard of it about its own axis. The links are point masses
(`mass_kg` of link j at the midpoint of frame origins o_{j-1} and o_j; `probe_mass_kg` at the
probe tip) under gravity along `gravity` (a unit vector in the base frame, default -z), so

    M_j = g (u_g x z_{j-1}) . sum_{bodies b outboard of j} m_b (c_b - o_{j-1})     [N·m]

and the deflection is small: P = P_rigid + sum_j k_j M_j z_{j-1} x (P_rigid - o_{j-1}). Only
the products of stiffness and mass are visible to any measurement (twice the mass and half
the stiffness bend the arm alike), so the masses are fixed data (from the drawing or a scale)
and k_j is identified. A joint whose axis is parallel to gravity (joint 1 on a level base)
feels no moment: its k has no effect and the analysis fixes it.

Thermal (`cte_link{j}`, `cte_probe`, ppm/K = µm per m and kelvin): link j's lengths a_j and
d_j, and the probe offset, expand with their temperature T over the reference (20 °C):
L(T) = L_ref (1 + cte 1e-6 (T - T_ref)). The lengths of a parameter set are those at the
reference temperature; `temperatures_c` (one per link and the probe; absent = reference) is
the state the set is evaluated at. At one temperature a CTE changes the lengths exactly as the
lengths themselves do, so the analysis can only separate it from them when the data span
several temperatures; at the reference temperature it has no effect at all.

Internal units (the Jacobian's): radians for the harmonics, µrad/(N·m) for k, ppm/K for the
CTEs; external: degrees, µrad/(N·m), ppm/K.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

JOINTS = 6
GRAVITY_M_S2 = 9.80665
REFERENCE_C = 20.0
BLOCKS = ("harmonics", "compliance", "thermal")
HARMONIC_TERMS = ("c1", "s1", "c2", "s2")
HARMONIC_NAMES = tuple(f"h{j}_{t}" for j in range(1, JOINTS + 1) for t in HARMONIC_TERMS)
COMPLIANCE_NAMES = tuple(f"k{j}" for j in range(1, JOINTS + 1))
THERMAL_NAMES = (*(f"cte_link{j}" for j in range(1, JOINTS + 1)), "cte_probe")
BLOCK_NAMES: dict[str, tuple[str, ...]] = {
    "harmonics": HARMONIC_NAMES,
    "compliance": COMPLIANCE_NAMES,
    "thermal": THERMAL_NAMES,
}
EXTENSION_NAMES = (*HARMONIC_NAMES, *COMPLIANCE_NAMES, *THERMAL_NAMES)
MATERIALS_PPM_PER_K = {"aluminium": 23.1, "steel": 11.5, "invar": 1.2, "carbon_fibre": 2.0}
"""Typical expansion coefficients a thermal block may name instead of a number."""
UNITS = {
    **dict.fromkeys(HARMONIC_NAMES, "deg"),
    **dict.fromkeys(COMPLIANCE_NAMES, "urad/N·m"),
    **dict.fromkeys(THERMAL_NAMES, "ppm/K"),
}


class ErrorModelError(ValueError):
    """A block of a parameter-set document that cannot describe an arm."""


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ErrorModelError(f"{where}: expected a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ErrorModelError(f"{where}: must be finite, got {value!r}")
    return number


def _list(value: Any, count: int, where: str) -> Sequence[Any]:
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != count:
        raise ErrorModelError(f"{where}: expected a list of {count} entries")
    return value


def _object(value: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ErrorModelError(f"{where}: expected an object")
    return value


@dataclass(frozen=True)
class Harmonics:
    """Per joint (c1, s1, c2, s2) in degrees."""

    coefficients_deg: tuple[tuple[float, float, float, float], ...] = ((0.0,) * 4,) * JOINTS

    @classmethod
    def from_dict(cls, block: Any) -> Harmonics:
        joints = _list(_object(block, "harmonics").get("joints"), JOINTS, "harmonics.joints")
        rows = []
        for j, joint in enumerate(joints, start=1):
            joint = _object(joint, f"harmonics.joints[{j}]")
            rows.append(
                tuple(
                    _number(joint.get(f"{t}_deg", 0.0), f"harmonics.joints[{j}].{t}_deg")
                    for t in HARMONIC_TERMS
                )
            )
        return cls(tuple(rows))

    def to_dict(self) -> dict[str, Any]:
        return {
            "joints": [
                {f"{t}_deg": v for t, v in zip(HARMONIC_TERMS, row, strict=True)}
                for row in self.coefficients_deg
            ]
        }


@dataclass(frozen=True)
class Compliance:
    """Per-joint compliance (µrad per N·m) under the gravity moment of fixed link masses."""

    k_urad_per_nm: tuple[float, ...] = (0.0,) * JOINTS
    masses_kg: tuple[float, ...] = (0.0,) * JOINTS
    probe_mass_kg: float = 0.0
    gravity: tuple[float, float, float] = (0.0, 0.0, -1.0)

    @classmethod
    def from_dict(cls, block: Any) -> Compliance:
        block = _object(block, "compliance")
        joints = _list(block.get("joints"), JOINTS, "compliance.joints")
        k, masses = [], []
        for j, joint in enumerate(joints, start=1):
            joint = _object(joint, f"compliance.joints[{j}]")
            k.append(_number(joint.get("k_urad_per_nm", 0.0), f"compliance.joints[{j}].k"))
            mass = _number(joint.get("mass_kg", 0.0), f"compliance.joints[{j}].mass_kg")
            if mass < 0.0:
                raise ErrorModelError(f"compliance.joints[{j}].mass_kg: must not be negative")
            masses.append(mass)
        probe = _number(block.get("probe_mass_kg", 0.0), "compliance.probe_mass_kg")
        gravity = [
            _number(v, "compliance.gravity")
            for v in _list(block.get("gravity", [0.0, 0.0, -1.0]), 3, "compliance.gravity")
        ]
        size = math.sqrt(sum(v * v for v in gravity))
        if probe < 0.0 or size == 0.0:
            raise ErrorModelError(
                "compliance: probe_mass_kg must not be negative and gravity must be a direction"
            )
        return cls(tuple(k), tuple(masses), probe, tuple(v / size for v in gravity))

    def to_dict(self) -> dict[str, Any]:
        return {
            "joints": [
                {"k_urad_per_nm": k, "mass_kg": m}
                for k, m in zip(self.k_urad_per_nm, self.masses_kg, strict=True)
            ],
            "probe_mass_kg": self.probe_mass_kg,
            "gravity": list(self.gravity),
        }


@dataclass(frozen=True)
class Thermal:
    """Expansion of each link's lengths (and the probe's) with its temperature."""

    cte_ppm_per_k: tuple[float, ...] = (0.0,) * (JOINTS + 1)
    reference_c: float = REFERENCE_C
    sensors: tuple[int, ...] = (*range(JOINTS), JOINTS - 1)
    temperatures_c: tuple[float, ...] | None = None

    @classmethod
    def from_dict(cls, block: Any) -> Thermal:
        block = _object(block, "thermal")
        materials = {**MATERIALS_PPM_PER_K, **_object(block.get("materials", {}), "materials")}
        entries = [*_list(block.get("links"), JOINTS, "thermal.links"), block.get("probe", {})]
        ctes, sensors = [], []
        for j, entry in enumerate(entries, start=1):
            where = "thermal.probe" if j > JOINTS else f"thermal.links[{j}]"
            entry = _object(entry, where)
            raw = entry.get("cte_ppm_per_k", entry.get("material", 0.0))
            if isinstance(raw, str):
                if raw not in materials:
                    raise ErrorModelError(f"{where}: unknown material {raw!r}")
                raw = materials[raw]
            ctes.append(_number(raw, f"{where}.cte_ppm_per_k"))
            sensor = entry.get("sensor", min(j, JOINTS) - 1)
            if isinstance(sensor, bool) or not isinstance(sensor, int) or sensor < 0:
                raise ErrorModelError(f"{where}.sensor: expected a sensor index (0, 1, ...)")
            sensors.append(sensor)
        temperatures = block.get("temperatures_c")
        if temperatures is not None:
            temperatures = tuple(
                _number(v, "thermal.temperatures_c")
                for v in _list(temperatures, JOINTS + 1, "thermal.temperatures_c")
            )
        reference = _number(block.get("reference_c", REFERENCE_C), "thermal.reference_c")
        return cls(tuple(ctes), reference, tuple(sensors), temperatures)

    def to_dict(self) -> dict[str, Any]:
        entries = [
            {"cte_ppm_per_k": c, "sensor": s}
            for c, s in zip(self.cte_ppm_per_k, self.sensors, strict=True)
        ]
        block: dict[str, Any] = {
            "reference_c": self.reference_c,
            "links": entries[:JOINTS],
            "probe": entries[JOINTS],
        }
        if self.temperatures_c is not None:
            block["temperatures_c"] = list(self.temperatures_c)
        return block

    def excess_k(self) -> tuple[float, ...]:
        """Each link's (and the probe's) temperature over the reference, K."""
        if self.temperatures_c is None:
            return (0.0,) * (JOINTS + 1)
        return tuple(t - self.reference_c for t in self.temperatures_c)

    def at_sensors(self, readings_c: Sequence[float | None]) -> Thermal:
        """The block evaluated at sensor readings (None: invalid, that link stays at reference)."""
        temperatures = []
        for sensor in self.sensors:
            value = readings_c[sensor] if sensor < len(readings_c) else None
            temperatures.append(self.reference_c if value is None else float(value))
        return replace(self, temperatures_c=tuple(temperatures))


@dataclass(frozen=True)
class ErrorTerms:
    """The optional blocks of one parameter set; all None is the plain DH model."""

    harmonics: Harmonics | None = None
    compliance: Compliance | None = None
    thermal: Thermal | None = None
    _values: dict[str, float] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        values: dict[str, float] = {}
        if self.harmonics is not None:
            flat = [v for row in self.harmonics.coefficients_deg for v in row]
            values.update(zip(HARMONIC_NAMES, flat, strict=True))
        if self.compliance is not None:
            values.update(zip(COMPLIANCE_NAMES, self.compliance.k_urad_per_nm, strict=True))
        if self.thermal is not None:
            values.update(zip(THERMAL_NAMES, self.thermal.cte_ppm_per_k, strict=True))
        object.__setattr__(self, "_values", values)

    @classmethod
    def from_dict(cls, document: Mapping[str, Any]) -> ErrorTerms:
        def block(name: str, kind: Any) -> Any:
            return None if document.get(name) is None else kind.from_dict(document[name])

        return cls(
            block("harmonics", Harmonics),
            block("compliance", Compliance),
            block("thermal", Thermal),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            name: getattr(self, name).to_dict()
            for name in BLOCKS
            if getattr(self, name) is not None
        }

    @property
    def blocks(self) -> tuple[str, ...]:
        return tuple(name for name in BLOCKS if getattr(self, name) is not None)

    @property
    def names(self) -> tuple[str, ...]:
        """The parameter names these blocks add, in EXTENSION_NAMES order."""
        return tuple(n for b in self.blocks for n in BLOCK_NAMES[b])

    def value(self, name: str) -> float:
        if name not in self._values:
            block = next(b for b, names in BLOCK_NAMES.items() if name in names)
            raise ErrorModelError(
                f"parameter {name!r} belongs to the {block!r} block, which this parameter set "
                f"does not have: add a {block!r} block (or calibrate with --model dh+{block})"
            )
        return self._values[name]

    def with_values(self, updates: Mapping[str, float]) -> ErrorTerms:
        values = {**self._values}
        for name, number in updates.items():
            self.value(name)
            values[name] = float(number)
        terms = self
        if self.harmonics is not None:
            flat = [values[n] for n in HARMONIC_NAMES]
            rows = tuple(tuple(flat[4 * j : 4 * j + 4]) for j in range(JOINTS))
            terms = replace(terms, harmonics=Harmonics(rows))
        if self.compliance is not None:
            k = tuple(values[n] for n in COMPLIANCE_NAMES)
            terms = replace(terms, compliance=replace(self.compliance, k_urad_per_nm=k))
        if self.thermal is not None:
            cte = tuple(values[n] for n in THERMAL_NAMES)
            terms = replace(terms, thermal=replace(self.thermal, cte_ppm_per_k=cte))
        return terms

    def with_blocks(self, blocks: Sequence[str]) -> ErrorTerms:
        """These terms with every named block present (new ones with zero coefficients)."""
        if all(getattr(self, b) is not None for b in blocks):
            return self
        defaults = {"harmonics": Harmonics(), "compliance": Compliance(), "thermal": Thermal()}
        present = {b: getattr(self, b) or defaults[b] for b in blocks}
        return replace(self, **present)

    def structural(self) -> ErrorTerms:
        """The same blocks with the harmonics and stiffnesses at zero: a rigid arm whose
        encoders read true, where generic artefact observations (built by DH inverse
        kinematics) are consistent. The thermal state is a length scaling and stays."""
        return self.with_values(dict.fromkeys((*self.harmonic_names, *self.compliance_names), 0.0))

    @property
    def harmonic_names(self) -> tuple[str, ...]:
        return HARMONIC_NAMES if self.harmonics is not None else ()

    @property
    def compliance_names(self) -> tuple[str, ...]:
        return COMPLIANCE_NAMES if self.compliance is not None else ()


def parse_model(model: str | Sequence[str] | None) -> tuple[str, ...]:
    """`"dh+harmonics+compliance"` -> ("harmonics", "compliance"); "dh" or None -> ()."""
    if model is None:
        return ()
    parts = model.split("+") if isinstance(model, str) else list(model)
    parts = [p.strip() for p in parts if p.strip()]
    if not parts or parts[0] != "dh":
        raise ErrorModelError(
            f"model {model!r}: a model is 'dh' followed by optional blocks joined with '+', "
            f"e.g. 'dh+harmonics' ({', '.join(BLOCKS)})"
        )
    unknown = [p for p in parts[1:] if p not in BLOCKS]
    if unknown:
        raise ErrorModelError(
            f"model {model!r}: unknown block(s) {', '.join(map(repr, unknown))}; "
            f"the blocks are {', '.join(BLOCKS)}"
        )
    return tuple(b for b in BLOCKS if b in parts[1:])


def model_label(blocks: Sequence[str]) -> str:
    return "+".join(("dh", *(b for b in BLOCKS if b in blocks)))


def fixed_term_reason(name: str, absorbed_by: Sequence[str]) -> str:
    """Why the identifiability analysis holds an error-model term at its nominal value."""
    others = ", ".join(absorbed_by)
    if name.startswith("cte_"):
        if not absorbed_by:
            return f"the data were taken at the reference temperature: {name} has no effect"
        return (
            f"the data were taken at one temperature, where {name} acts exactly as a change of "
            f"{others}: held at its nominal (material) value; data at several temperatures "
            "would separate it"
        )
    joint = name[1 : name.index("_")] if name.startswith("h") else name[1:]
    if name.startswith("k"):
        if not absorbed_by:
            return (
                f"no gravity moment acts about joint {joint}'s axis (parallel to gravity, or "
                "the outboard masses lie on it)"
            )
        return f"joint {joint}'s gravity deflection acts exactly as a change of {others}"
    if not absorbed_by:
        return f"joint {joint}'s encoder harmonic {name} does not move these observations"
    return f"joint {joint}'s encoder harmonic {name} acts exactly as a change of {others}"
