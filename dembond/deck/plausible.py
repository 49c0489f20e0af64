"""The unit-mistake guard: values far outside the physical range of their quantity.

A deck is SI throughout, so Young's modulus 70 (meant: 70 GPa) or a radius of 5 (meant: 5 mm) is
valid but almost surely wrong, and typically ends in an instability several steps later. Each key
that has a plausible range declares it with `key(..., plausible=(lo, hi), typical=...)` in
deck/models.py; a value outside it is accepted with a warning that names the key, the range and
the SI prefix that would bring it to the quantity's typical magnitude.
"""

from __future__ import annotations

import math

from pydantic import BaseModel

from .errors import Issue, KeyPath, MarkTable

# The unit a user most likely meant, per SI unit: (factor to SI, name).
LIKELY_UNITS = {
    "Pa": [(1e3, "kPa"), (1e6, "MPa"), (1e9, "GPa")],
    "N/m^3": [(1e6, "N/cm^3"), (1e9, "N/mm^3"), (1e12, "kN/mm^3")],
    "kg/m^3": [(1e3, "g/cm^3 (or kg/dm^3)"), (1e-3, "g/m^3")],
    "m": [(1e-2, "cm"), (1e-3, "mm"), (1e-6, "um")],
    "s": [(1e-3, "ms"), (1e-6, "us"), (1e-9, "ns")],
}


def _suggestion(value: float, unit: str, plausible: tuple, typical: float) -> str:
    """'did you mean 70 GPa = 7e+10?' for the unit that puts |value| in range, closest to typical."""
    lo, hi = plausible
    candidates = [(abs(math.log10(abs(value) * factor / typical)), factor, name)
                  for factor, name in LIKELY_UNITS.get(unit, []) if lo <= abs(value) * factor <= hi]
    if not candidates:
        return ""
    _, factor, name = min(candidates)
    return f": did you mean {value:g} {name} = {value * factor:.3g}?"


def _values(value, path: KeyPath):
    """(path, number) of a scalar or a vector's components."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        yield path, float(value)
    elif isinstance(value, tuple):
        for k, item in enumerate(value):
            if isinstance(item, (int, float)):
                yield path + (k,), float(item)


def implausible_values(model: BaseModel, path: KeyPath = ()) -> list[tuple[KeyPath, str]]:
    """(key path, message) of every value outside its key's plausible range, in deck order."""
    found = []
    for name, field in type(model).model_fields.items():
        value = getattr(model, name)
        extra = field.json_schema_extra if isinstance(field.json_schema_extra, dict) else {}
        here = path + (name,)
        if "plausible" in extra and value is not None:
            lo, hi = extra["plausible"]
            unit = extra.get("unit", "")
            for where, number in _values(value, here):
                if number != 0.0 and math.isfinite(number) and not lo <= abs(number) <= hi:
                    found.append((where, f"{number:g} {unit} is outside the plausible range {lo:g} to {hi:g} {unit}"
                                         f" (every value is SI){_suggestion(number, unit, (lo, hi), extra['typical'])}"))
        items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
        for k, item in items:
            if isinstance(item, BaseModel):
                found += implausible_values(item, here + (k,))
        if isinstance(value, BaseModel):
            found += implausible_values(value, here)
    return found


def suspect_hint(keys) -> str:
    """What an error that may follow from a unit mistake adds: the warned keys to check first."""
    if not keys:
        return ""
    return (f"\nThe deck has values outside their physical range, likely in the wrong unit (every value is "
            f"SI): check {', '.join(keys)} first.")


def unit_warnings(deck, marks: MarkTable) -> list[Issue]:
    """The deck's implausible values as issues at their lines (warnings: the deck stays valid)."""
    return [marks.issue(path, message) for path, message in implausible_values(deck)]
