"""The deck's optional `protocol` section: which laboratory test a run models (issue 4).

`dembond summarize` uses it to report engineering results (modulus, strength, ...); the analysis is
in dembond/analysis/protocols.py. Added to DECK.md's keys:

    protocol:
      kind: ucs | brazilian | bending | tension | impact | fretting
      load: top            # wall, or group with `motion`, that loads the specimen
      support: bottom      # (optional) the opposite wall/group; stress then uses the mean force
      axis: [0, 0, -1]     # unit loading direction: the way the load moves (into the specimen for
                           # ucs/brazilian/bending, away from it for tension)
      length: 0.02         # ucs/tension: gauge length (strain = displacement / length)
      area: 3.1e-4         # ucs/tension: loaded cross-section (stress = F / area)
      diameter: 0.02       # brazilian: sigma_t = 2 F / (pi D t)
      thickness: 0.01
      span: 0.04           # bending: sigma_f = 3 F L / (2 b h^2)
      width: 0.01
      height: 0.01
      modulus_window: [0.1, 0.5]   # ucs/tension (default as shown): fit E where stress is within
                                   # these fractions of the peak, on the loading branch

Every value is SI. Which keys each kind needs and accepts is in KIND_KEYS; a key a kind does not use
is an error (it would be silently ignored otherwise).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Optional

from pydantic import model_validator

from .models import DeckModel, Name, Number, Positive, UnitVector, did_you_mean, key

KINDS = ("ucs", "brazilian", "bending", "tension", "impact", "fretting")
DEFAULT_MODULUS_WINDOW = (0.1, 0.5)

# kind -> (required keys, optional keys); `kind` itself is always there.
KIND_KEYS = {
    "ucs": (("load", "axis", "length", "area"), ("support", "modulus_window")),
    "tension": (("load", "axis", "length", "area"), ("support", "modulus_window")),
    "brazilian": (("load", "axis", "diameter", "thickness"), ("support",)),
    "bending": (("load", "axis", "span", "width", "height"), ("support",)),
    "impact": ((), ("load",)),
    "fretting": ((), ("load",)),
}
QUASI_STATIC = ("ucs", "tension", "brazilian", "bending")
STRENGTH_NAMES = {
    "ucs": "uniaxial compressive strength",
    "tension": "tensile strength",
    "brazilian": "indirect (Brazilian) tensile strength",
    "bending": "flexural strength",
}


class Protocol(DeckModel):
    kind: Annotated[Literal[KINDS], key("the test: ucs | brazilian | bending | tension | impact | fretting", "-")]
    load: Annotated[Optional[Name], key("the wall, or group with motion, that loads the specimen", "-")] = None
    support: Annotated[Optional[Name], key("the opposite wall or group; stress then uses the mean of both "
                                           "forces", "-")] = None
    axis: Annotated[Optional[UnitVector], key("unit direction the load moves in (forces and displacements are "
                                              "positive along it)", "-")] = None
    length: Annotated[Optional[Positive], key("ucs, tension: gauge length (strain = displacement / length)",
                                              "m")] = None
    area: Annotated[Optional[Positive], key("ucs, tension: loaded cross-section (stress = F / area)", "m^2")] = None
    diameter: Annotated[Optional[Positive], key("brazilian: disc diameter D (sigma_t = 2 F / (pi D t))", "m")] = None
    thickness: Annotated[Optional[Positive], key("brazilian: disc thickness t", "m")] = None
    span: Annotated[Optional[Positive], key("bending: support span L (sigma_f = 3 F L / (2 b h^2))", "m")] = None
    width: Annotated[Optional[Positive], key("bending: beam width b", "m")] = None
    height: Annotated[Optional[Positive], key("bending: beam height h", "m")] = None
    modulus_window: Annotated[Optional[tuple[Number, Number]],
                              key("ucs, tension: fit E where stress is within these fractions of the peak, on the "
                                  "loading branch (default [0.1, 0.5])", "-")] = None

    @model_validator(mode="after")
    def _window(self):
        if self.modulus_window is None:
            if self.kind in ("ucs", "tension"):
                self.modulus_window = DEFAULT_MODULUS_WINDOW
        else:
            lo, hi = self.modulus_window
            if not 0.0 <= lo < hi <= 1.0:
                raise ValueError(f"modulus_window must be [lo, hi] with 0 <= lo < hi <= 1, got [{lo!r}, {hi!r}]")
        return self


def _velocity_of(deck, name: str):
    """The constant velocity of a wall or group called `name`, or None (fixed, oscillating, servo)."""
    for wall in deck.walls:
        if wall.name == name:
            return getattr(wall.motion, "velocity", None)
    for group in deck.groups:
        if group.name == name:
            return getattr(group.motion, "velocity", None)
    return None


def check_protocol(deck) -> list:
    """Cross-section problems of the protocol section: [(key path, message)]."""
    p = deck.protocol
    if p is None:
        return []
    issues = []
    required, optional = KIND_KEYS[p.kind]
    for key in required:
        if getattr(p, key) is None:
            issues.append((("protocol",), f"missing required key '{key}' for a {p.kind} protocol"))
    for key in Protocol.model_fields:
        if key != "kind" and key not in required + optional and getattr(p, key) is not None:
            uses = ", ".join(required + optional) or "no other keys"
            issues.append((("protocol", key), f"not used by a {p.kind} protocol (it takes {uses})"))

    wall_names = [w.name for w in deck.walls]
    moving_groups = [g.name for g in deck.groups if g.motion is not None]
    loaded_groups = [g.name for g in deck.groups if g.motion is None]
    for role in ("load", "support"):
        name = getattr(p, role)
        if name is None or name in wall_names or name in moving_groups:
            continue
        if name in loaded_groups:
            message = (f"group '{name}' has a `load`, not a `motion`: its reaction force is not recorded "
                       f"(name a wall or a group with motion)")
        else:
            choices = wall_names + moving_groups
            message = f"unknown wall or moving group '{name}'" + (
                did_you_mean(name, choices) or f" (walls and groups with motion: {', '.join(choices) or 'none'})")
        issues.append((("protocol", role), message))
    if p.load is not None and p.load == p.support:
        issues.append((("protocol", "support"), f"must differ from load ('{p.load}')"))

    if p.kind in QUASI_STATIC and p.axis is not None and p.load is not None:
        velocity = _velocity_of(deck, p.load)
        if velocity is not None:
            along = sum(a * v for a, v in zip(p.axis, velocity))
            speed = math.sqrt(sum(v * v for v in velocity))
            if speed > 0 and along < -1e-9 * speed:
                issues.append((("protocol", "axis"),
                               f"points against the velocity {list(velocity)} of '{p.load}': the axis is the "
                               f"direction the load moves (forces and displacements are positive along it)"))

    if p.kind == "fretting":
        oscillating = [w.name for w in deck.walls if getattr(w.motion, "oscillate", None) is not None]
        if p.load is not None:
            if p.load in wall_names and p.load not in oscillating:
                issues.append((("protocol", "load"), f"wall '{p.load}' does not oscillate (a fretting "
                                                     f"protocol needs motion: {{oscillate: ...}})"))
            elif p.load in moving_groups:
                issues.append((("protocol", "load"), f"must be an oscillating wall, not group '{p.load}'"))
        elif len(oscillating) != 1:
            found = ", ".join(oscillating) if oscillating else "none"
            issues.append((("protocol",), f"a fretting protocol needs `load` naming the oscillating wall "
                                          f"(oscillating walls: {found})"))
    return issues
