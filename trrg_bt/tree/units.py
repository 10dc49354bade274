"""Units named by parameter suffix, and conversion of "<number> <unit>" strings.

Code works in SI; a parameter's name carries its unit (`speed_rad_s`), and a YAML
value may spell a compatible unit explicitly ("90 deg/s") to be converted.
"""

from __future__ import annotations

import math
import re

# Parameter-name suffix -> canonical unit. Longest suffix wins.
SUFFIX_UNITS: dict[str, str] = {
    "_rad_s_n": "rad/s/N",  # an admittance: speed per newton
    "_m_s_n": "m/s/N",  # a gain: speed per newton
    "_m_s2_n": "m/s^2/N",  # a gain: speed per newton-second
    "_m_per_rad": "m/rad",  # a screw's pitch: advance per turn
    "_rad_s2": "rad/s^2",
    "_rad_s": "rad/s",
    "_rad": "rad",
    "_m_s2": "m/s^2",
    "_m_s": "m/s",
    "_mm": "mm",
    "_m": "m",
    "_n_s": "N/s",
    "_n_m": "N*m",
    "_n": "N",
    "_hz": "Hz",
    "_s": "s",
    "_px": "px",
    "_a": "A",
    "_ratio": "1",  # dimensionless: a multiple of another value
    "_exponent": "1",  # dimensionless: the power a value is raised to
    "_1_s2": "1/s^2",  # a gain: per second squared
    "_1_s": "1/s",  # a gain or a rate: per second
}

# Suffixes of units that are not SI: recognised only to point the user to the SI name.
NON_SI_SUFFIXES: dict[str, str] = {
    "_deg_s": "deg/s",
    "_deg": "deg",
    "_rpm": "rpm",
    "_mm_s": "mm/s",
    "_cm": "cm",
    "_ms": "ms",
    "_min": "min",
    "_kn": "kN",
}

# Canonical unit -> {spelling accepted in YAML: factor to the canonical unit}.
COMPATIBLE_UNITS: dict[str, dict[str, float]] = {
    "rad": {"rad": 1.0, "deg": math.pi / 180.0},
    "rad/s": {"rad/s": 1.0, "deg/s": math.pi / 180.0, "rpm": 2.0 * math.pi / 60.0},
    "rad/s^2": {"rad/s^2": 1.0, "deg/s^2": math.pi / 180.0},
    "m": {"m": 1.0, "cm": 1e-2, "mm": 1e-3},
    "mm": {"mm": 1.0, "m": 1e3, "cm": 10.0},
    "m/s": {"m/s": 1.0, "mm/s": 1e-3, "cm/s": 1e-2},
    "m/rad": {"m/rad": 1.0, "mm/rad": 1e-3, "mm/deg": 1e-3 * 180.0 / math.pi},
    "m/s^2": {"m/s^2": 1.0, "mm/s^2": 1e-3},
    "s": {"s": 1.0, "ms": 1e-3, "min": 60.0},
    "N": {"N": 1.0},
    "N/s": {"N/s": 1.0},
    "N*m": {"N*m": 1.0, "Nm": 1.0, "N*mm": 1e-3},
    "Hz": {"Hz": 1.0, "kHz": 1e3},
    "px": {"px": 1.0},
    "A": {"A": 1.0, "mA": 1e-3},
}

# Each part has one way to match (digits, then a fraction only after a dot), so a long
# string that is no quantity is refused in linear time, not after quadratic backtracking.
_QUANTITY = re.compile(
    r"^\s*([-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-z][A-Za-z*/^0-9]*)\s*$"
)


def unit_of(name: str) -> str | None:
    """The unit a parameter's name declares, or None for a unitless name."""
    lowered = name.lower()
    for suffix in sorted(SUFFIX_UNITS, key=len, reverse=True):
        if lowered.endswith(suffix) and len(lowered) > len(suffix):
            return SUFFIX_UNITS[suffix]
    return None


def strip_unit(name: str) -> str:
    """The stem of a name without its unit suffix (`speed_rad_s`, `speed_deg_s` -> `speed`)."""
    suffixes = sorted({*SUFFIX_UNITS, *NON_SI_SUFFIXES}, key=len, reverse=True)
    for suffix in suffixes:
        if name.lower().endswith(suffix) and len(name) > len(suffix):
            return name[: -len(suffix)]
    return name


def spelled_unit(name: str) -> str | None:
    """The unit a name spells, SI or not (`speed_deg_s` -> 'deg/s')."""
    lowered = name.lower()
    table = {**SUFFIX_UNITS, **NON_SI_SUFFIXES}
    for suffix in sorted(table, key=len, reverse=True):
        if lowered.endswith(suffix) and len(lowered) > len(suffix):
            return table[suffix]
    return None


class UnitError(ValueError):
    """A quantity string whose unit does not fit the parameter."""


def parse_quantity(text: str, unit: str | None) -> float | None:
    """Convert "<number> <unit>" to `unit`; None if `text` is not a quantity at all.

    Raises:
        UnitError: the text is a quantity but its unit is unknown or incompatible.
    """
    try:  # YAML 1.1 reads "1e6" as a string: a bare number is still a number
        return float(text)
    except ValueError:
        pass
    match = _QUANTITY.match(text)
    if match is None:
        return None
    number, spelled = float(match.group(1)), match.group(2)
    if unit is None:
        raise UnitError(f"'{text}' has a unit ({spelled}) but this parameter is unitless")
    accepted = COMPATIBLE_UNITS.get(unit, {unit: 1.0})
    if spelled not in accepted:
        raise UnitError(
            f"'{text}' is in {spelled}, but this parameter is in {unit}"
            f" (accepted: {', '.join(accepted)})"
        )
    return number * accepted[spelled]
