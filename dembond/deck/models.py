"""Pydantic models of the input deck, format 1 (DECK.md): one model per section, keys as documented.

Checks that need only one value live on the field types; checks across sections (material names,
needed interaction pairs, unique names) are in `cross_check`, run after the models validate.
"""

from __future__ import annotations

import difflib
import math
from itertools import combinations_with_replacement
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union

from pydantic import (
    AfterValidator,
    AllowInfNan,
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    PlainValidator,
    PrivateAttr,
    Strict,
    StringConstraints,
    Tag,
    ValidationInfo,
    field_validator,
    model_validator,
)

from .errors import DeckError, KeyPath, MarkTable, dotted

# Features the schema accepts but the engine does not run yet: (key path pattern, message), '*' matches
# any list index. Remove an entry when its feature lands in the engine.
NOT_YET_SUPPORTED = [
]

UNIT_TOLERANCE = 1e-9


def unsupported_features(paths) -> list[tuple[KeyPath, str]]:
    """The NOT_YET_SUPPORTED entries that occur among the deck's key paths."""

    def matches(path, pattern):
        return len(path) == len(pattern) and all(p == "*" or p == q for p, q in zip(pattern, path))

    return [(path, message) for path in paths for pattern, message in NOT_YET_SUPPORTED
            if matches(path, pattern)]


def did_you_mean(word: str, choices) -> str:
    close = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1)
    return f"; did you mean '{close[0]}'?" if close else ""


# ---- value types -------------------------------------------------------------------------------

def _check(accept, requirement: str):
    def validate(value):
        if not accept(value):
            raise ValueError(f"must be {requirement}, got {value!r}")
        return value

    validate.requirement = requirement  # the allowed range, for the key reference (deck/reference.py)
    return AfterValidator(validate)


def key(meaning: str, unit: str = "", plausible: Optional[tuple[float, float]] = None, typical: float = None):
    """A deck key's documentation, read by `dembond keys`, docs/deck.md and the unit guard.

    unit: the SI unit ("-" for a number without one, a name or a flag; "" for a section).
    plausible: (lo, hi) of |value| outside which the value is most likely in the wrong unit
    (deck/plausible.py warns); typical: a usual magnitude, to suggest the intended unit."""
    extra = {"unit": unit}
    if plausible is not None:
        extra["plausible"] = plausible
        extra["typical"] = typical if typical is not None else math.sqrt(plausible[0] * plausible[1])
    return Field(description=meaning, json_schema_extra=extra)


def _unit_vector(value, info: ValidationInfo):
    norm = math.sqrt(sum(c * c for c in value))
    if abs(norm - 1.0) > UNIT_TOLERANCE:
        hint = ""
        if norm > 0:
            hint = "; did you mean [" + ", ".join(f"{c / norm:.12g}" for c in value) + "]?"
        raise ValueError(f"{info.field_name} must be a unit vector (|n| = {round(norm, 12)!r}){hint}")
    return value


_unit_vector.requirement = "a unit vector"


Number = Annotated[float, Strict(), AllowInfNan(False)]
Positive = Annotated[Number, _check(lambda x: x > 0, "> 0")]
NonNegative = Annotated[Number, _check(lambda x: x >= 0, ">= 0")]
Fraction = Annotated[Number, _check(lambda x: 0 < x <= 1, "in (0, 1]")]
DampingCoefficient = Annotated[Number, _check(lambda x: 0 <= x < 1, "in [0, 1)")]
# Strengths may be .inf: an unbreakable bond.
Strength = Annotated[float, Strict(), _check(lambda x: x > 0, "> 0")]
NonNegativeInt = Annotated[int, Strict(), _check(lambda x: x >= 0, ">= 0")]
Name = Annotated[str, StringConstraints(strict=True, min_length=1)]
Vector = tuple[Number, Number, Number]
UnitVector = Annotated[Vector, AfterValidator(_unit_vector)]
MaterialPair = tuple[Name, Name]
ZERO = (0.0, 0.0, 0.0)


class DeckModel(BaseModel):
    model_config = ConfigDict(extra="forbid")

    @model_validator(mode="before")
    @classmethod
    def _remember_allowed_keys(cls, data: Any, info: ValidationInfo):
        # Unknown-key errors do not say which model rejected them; note this mapping's keys for the hint.
        if isinstance(data, dict) and info.context is not None:
            keys = [field.alias or name for name, field in cls.model_fields.items()]
            info.context.setdefault("allowed_keys", {})[id(data)] = keys
        return data


def _exactly_one(model: BaseModel, names: list[str]) -> list[str]:
    given = [n for n in names if getattr(model, n) is not None]
    if len(given) != 1:
        options = ", ".join(names[:-1]) + " or " + names[-1]
        got = f" (got {' and '.join(given)})" if given else ""
        raise ValueError(f"give exactly one of {options}{got}")
    return given


# ---- materials and interactions ----------------------------------------------------------------

class Material(DeckModel):
    density: Annotated[Positive, key("mass density rho of the solid", "kg/m^3", (50.0, 2.5e4), 3000.0)]
    youngs_modulus: Annotated[Positive, key("Young's modulus E (Hertz-Mindlin contacts; MODEL.md section 3)", "Pa",
                                            (1e5, 2e12), 7e10)]
    poisson_ratio: Annotated[Number, _check(lambda x: -1 < x < 0.5, "in (-1, 0.5)"),
                             key("Poisson's ratio nu", "-")]


class Interaction(DeckModel):
    """Hertz-Mindlin parameters of one unordered material pair; restitution 0 is allowed."""

    materials: Annotated[MaterialPair, key("the unordered pair of material names this entry is for", "-")]
    restitution: Annotated[Number, _check(lambda x: 0 <= x <= 1, "in [0, 1]"),
                           key("coefficient of restitution e of a normal impact (sets the normal and tangential "
                               "damping, MODEL.md section 3)", "-")]
    friction: Annotated[NonNegative, key("static (Coulomb) friction coefficient mu_s", "-")]
    rolling_friction: Annotated[NonNegative, key("rolling friction coefficient mu_r (type A constant torque)",
                                                 "-")] = 0.0


# ---- regions and particle sources --------------------------------------------------------------

class Box(DeckModel):
    min: Annotated[Vector, key("lowest corner [x, y, z]", "m")]
    max: Annotated[Vector, key("highest corner [x, y, z]", "m")]

    @model_validator(mode="after")
    def _min_below_max(self):
        for axis, lo, hi in zip("xyz", self.min, self.max):
            if not lo < hi:
                raise ValueError(f"min must be < max in every component ({axis}: {lo!r} >= {hi!r})")
        return self


class RegionCylinder(DeckModel):
    """From `base` along the unit `axis` for `height`."""

    base: Annotated[Vector, key("centre of the bottom face", "m")]
    axis: Annotated[UnitVector, key("unit vector from the base along the cylinder", "-")]
    radius: Annotated[Positive, key("cylinder radius", "m")]
    height: Annotated[Positive, key("length along the axis", "m")]


class RegionSphere(DeckModel):
    """The ball of `radius` around `center`."""

    center: Annotated[Vector, key("centre of the ball", "m")]
    radius: Annotated[Positive, key("radius of the ball", "m")]


class Region(DeckModel):
    box: Annotated[Optional[Box], key("an axis-aligned box")] = None
    cylinder: Annotated[Optional[RegionCylinder], key("a solid cylinder")] = None
    sphere: Annotated[Optional[RegionSphere], key("a ball")] = None

    @model_validator(mode="after")
    def _one_shape(self):
        _exactly_one(self, ["box", "cylinder", "sphere"])
        return self


class ConstantRadius(DeckModel):
    distribution: Annotated[Literal["constant"], key("every sphere has the same radius", "-")]
    value: Annotated[Positive, key("the radius", "m", (1e-8, 1.0), 1e-3)]


class _BoundedRadius(DeckModel):
    min: Annotated[Positive, key("smallest radius drawn (the distribution is truncated here)", "m", (1e-8, 1.0), 1e-3)]
    max: Annotated[Positive, key("largest radius drawn (the distribution is truncated here)", "m", (1e-8, 1.0), 1e-3)]

    @model_validator(mode="after")
    def _min_not_above_max(self):
        if self.min > self.max:
            raise ValueError(f"min must be <= max ({self.min!r} > {self.max!r})")
        return self


class UniformRadius(_BoundedRadius):
    distribution: Annotated[Literal["uniform"], key("radii uniform in [min, max]", "-")]


class NormalRadius(_BoundedRadius):
    distribution: Annotated[Literal["normal"], key("radii normally distributed, truncated to [min, max]", "-")]
    mean: Annotated[Positive, key("mean radius", "m", (1e-8, 1.0), 1e-3)]
    std: Annotated[NonNegative, key("standard deviation of the radius", "m")]


class LognormalRadius(_BoundedRadius):
    distribution: Annotated[Literal["lognormal"], key("radii log-normally distributed, truncated to [min, max]",
                                                      "-")]
    median: Annotated[Positive, key("median radius", "m", (1e-8, 1.0), 1e-3)]
    sigma: Annotated[NonNegative, key("standard deviation of ln(radius)", "-")]


RadiusDistribution = Annotated[
    Union[ConstantRadius, UniformRadius, NormalRadius, LognormalRadius],
    Field(discriminator="distribution"),
]


class ListItem(DeckModel):
    """One particle; force and torque are constant external loads."""

    position: Annotated[Vector, key("centre [x, y, z]", "m")]
    radius: Annotated[Positive, key("sphere radius", "m", (1e-8, 1.0), 1e-3)]
    velocity: Annotated[Vector, key("initial velocity", "m/s")] = ZERO
    angular_velocity: Annotated[Vector, key("initial angular velocity", "rad/s")] = ZERO
    force: Annotated[Vector, key("constant external force", "N")] = ZERO
    torque: Annotated[Vector, key("constant external torque", "N m")] = ZERO


# A module-level alias: inside ParticleSource the name `list` is the field.
ParticleList = Annotated[list[ListItem], Field(min_length=1)]


class Lattice(DeckModel):
    """`spacing` is the nearest-neighbour centre distance; default 2 * radius (touching spheres)."""

    kind: Annotated[Literal["sc", "fcc", "hcp"], key("lattice type: simple cubic, face-centred cubic or "
                                                     "hexagonal close-packed", "-")]
    region: Annotated[Region, key("the region filled; every sphere lies inside it")]
    radius: Annotated[Positive, key("sphere radius", "m", (1e-8, 1.0), 1e-3)]
    spacing: Annotated[Optional[Positive], key("nearest-neighbour centre distance (default 2 * radius: touching "
                                                "spheres)", "m")] = None

    @model_validator(mode="after")
    def _default_spacing(self):
        if self.spacing is None:
            self.spacing = 2.0 * self.radius
        return self


class Pack(DeckModel):
    region: Annotated[Region, key("the region packed")]
    radius: Annotated[RadiusDistribution, key("the radius distribution (distribution: constant | uniform | normal | "
                                              "lognormal)")]
    solid_fraction: Annotated[Number, _check(lambda x: 0 < x < 1, "in (0, 1)"),
                              key("target solid fraction; the packing must reach it or fails with the value reached",
                                  "-")]


class ParticleSource(DeckModel):
    """Exactly one of list | lattice | pack | file; `file` is resolved against the deck's folder."""

    material: Annotated[Name, key("material of the source's particles (a name under materials)", "-")]
    list: Annotated[Optional[ParticleList], key("spheres given one by one")] = None
    lattice: Annotated[Optional[Lattice], key("spheres on a regular lattice filling a region")] = None
    pack: Annotated[Optional[Pack], key("a random packing of a region to a target solid fraction")] = None
    file: Annotated[Optional[Path], key("a specimen file, relative to the deck's folder: .h5 from `dembond pack`, "
                                        "or .csv with columns x,y,z,radius[,vx,vy,vz,wx,wy,wz]", "-")] = None
    # Added to DECK.md's keys: an initial velocity given to every particle of the source (on top of
    # a list item's or file's own), e.g. an agglomerate thrown at a wall.
    velocity: Annotated[Vector, key("initial velocity added to every particle of the source", "m/s")] = ZERO

    @field_validator("file")
    @classmethod
    def _relative_to_deck(cls, path: Optional[Path], info: ValidationInfo):
        deck_dir = (info.context or {}).get("deck_dir")
        if path is not None and deck_dir is not None and not path.is_absolute():
            path = (Path(deck_dir) / path).resolve()
        return path

    @model_validator(mode="after")
    def _one_kind(self):
        _exactly_one(self, ["list", "lattice", "pack", "file"])
        return self

    @property
    def kind(self) -> str:
        return next(k for k in ("list", "lattice", "pack", "file") if getattr(self, k) is not None)


# ---- bonds -------------------------------------------------------------------------------------

class BondDamping(DeckModel):
    normal: Annotated[DampingCoefficient, key("local non-viscous damping alpha_n of a bonded pair's relative motion "
                                              "along the bond and its twist (MODEL.md section 4)", "-")] = 0.7
    tangential: Annotated[DampingCoefficient, key("local non-viscous damping alpha_t of the shear and bending "
                                                  "motion", "-")] = 0.1


class UniformScatter(DeckModel):
    """Values drawn uniformly in nominal * (1 +/- range)."""

    distribution: Annotated[Literal["uniform"], key("factors uniform in [1 - range, 1 + range]", "-")]
    range: Annotated[DampingCoefficient, key("half width of the factor's range", "-")]


class WeibullScatter(DeckModel):
    distribution: Annotated[Literal["weibull"], key("factors Weibull distributed with mean 1", "-")]
    modulus: Annotated[Positive, key("Weibull modulus m (larger: less scatter)", "-")]


ScatterDistribution = Annotated[Union[UniformScatter, WeibullScatter], Field(discriminator="distribution")]


class Scatter(DeckModel):
    strength: Annotated[Optional[ScatterDistribution], key("per-bond factor on both strengths "
                                                           "(distribution: uniform | weibull)")] = None
    stiffness: Annotated[Optional[ScatterDistribution], key("per-bond factor on both stiffnesses "
                                                            "(distribution: uniform | weibull)")] = None


class Bonds(DeckModel):
    """Bond radius: radius_ratio * min(R_i, R_j), or an absolute `radius`; radius_ratio 1.0 if neither.

    `materials` defaults to every unordered pair of the deck's materials (filled in by Deck).
    """

    formation_time: Annotated[NonNegative, key("t_bond: the time at which bonds form, once", "s")] = 0.0
    contact_radius_factor: Annotated[Positive, key("f_c: pairs with d < f_c (R_i + R_j) bond; a bond whose pair "
                                                   "separates beyond it is lost", "-")] = 1.1
    radius_ratio: Annotated[Optional[Positive], key("bond radius R_B = radius_ratio * min(R_i, R_j) (default 1 "
                                                    "unless `radius` is given)", "-")] = None
    radius: Annotated[Optional[Positive], key("an absolute bond radius R_B instead of radius_ratio", "m",
                                              (1e-8, 1.0), 1e-3)] = None
    normal_stiffness: Annotated[Positive, key("S_n: normal stiffness per unit area of the bond", "N/m^3",
                                              (1e6, 1e21), 1e15)]
    shear_stiffness: Annotated[Positive, key("S_t: shear stiffness per unit area of the bond", "N/m^3",
                                             (1e6, 1e21), 1e15)]
    normal_strength: Annotated[Strength, key("sigma_max: tensile strength of the bond (.inf: never breaks in "
                                             "tension)", "Pa", (1e2, 1e11), 1e8)]
    shear_strength: Annotated[Strength, key("tau_max: shear strength of the bond (.inf: never breaks in shear)",
                                            "Pa", (1e2, 1e11), 1e8)]
    damping: Annotated[BondDamping, key("local non-viscous damping of bonded pairs")] = Field(
        default_factory=BondDamping)
    materials: Annotated[Optional[list[MaterialPair]], key("material pairs that may bond (default: every pair)",
                                                           "-")] = None
    scatter: Annotated[Optional[Scatter], key("per-bond scatter of strengths and stiffnesses, drawn at "
                                              "formation with the deck's seed")] = None

    @model_validator(mode="after")
    def _one_radius_rule(self):
        if self.radius_ratio is not None and self.radius is not None:
            raise ValueError("give either radius_ratio or radius, not both")
        if self.radius is None and self.radius_ratio is None:
            self.radius_ratio = 1.0
        return self


# ---- walls -------------------------------------------------------------------------------------

class Plane(DeckModel):
    """Infinite plane; particles live on the side the unit normal points to."""

    point: Annotated[Vector, key("a point of the plane", "m")]
    normal: Annotated[UnitVector, key("unit normal, pointing to the side the particles are on", "-")]


class SphereShape(DeckModel):
    center: Annotated[Vector, key("centre of the sphere at t = 0", "m")]
    radius: Annotated[Positive, key("radius of the sphere", "m")]


class CylinderShape(DeckModel):
    """Finite cylinder centred at `center`, `length` along the unit `axis`."""

    center: Annotated[Vector, key("centre of the cylinder at t = 0", "m")]
    axis: Annotated[UnitVector, key("unit vector along the cylinder's axis", "-")]
    radius: Annotated[Positive, key("radius of the cylinder", "m")]
    length: Annotated[Positive, key("length along the axis", "m")]


class VelocityMotion(DeckModel):
    """Constant velocity from time `start` (default 0); fixed before it."""

    velocity: Annotated[Vector, key("constant velocity", "m/s")]
    start: Annotated[NonNegative, key("time the motion starts (fixed before)", "s")] = 0.0


class Oscillation(DeckModel):
    amplitude: Annotated[Vector, key("amplitude vector a: position p0 + a sin(2 pi f t)", "m")]
    frequency: Annotated[Positive, key("frequency f", "Hz")]


class OscillateMotion(DeckModel):
    oscillate: Annotated[Oscillation, key("sinusoidal oscillation about the initial position")]


class Servo(DeckModel):
    axis: Annotated[UnitVector, key("unit direction the wall moves in to raise the load", "-")]
    force: Annotated[Number, key("target load: the particles' force on the wall against the axis", "N")]
    max_speed: Annotated[Positive, key("largest speed of the wall", "m/s")]


class ServoMotion(DeckModel):
    """Servo control along `servo.axis`; with `oscillate` the wall also oscillates (fretting: a
    servo-held normal load and a tangential stroke). The combination is an added key."""

    servo: Annotated[Servo, key("servo control that holds a target force")]
    oscillate: Annotated[Optional[Oscillation], key("an oscillation added to the servo motion (fretting)")] = None


def _motion_kind(value: Any) -> Optional[str]:
    # Tags contain a space so they never collide with deck keys in error locations.
    if isinstance(value, str):
        return "fixed motion"
    if isinstance(value, dict):
        return next((f"{key} motion" for key in ("servo", "oscillate") if key in value), "velocity motion")
    return {VelocityMotion: "velocity motion", OscillateMotion: "oscillate motion",
            ServoMotion: "servo motion", GroupVelocity: "velocity motion"}.get(type(value))


def _motion_union(*members):
    return Annotated[
        Union[tuple(Annotated[model, Tag(tag)] for tag, model in members)],
        Discriminator(_motion_kind, custom_error_type="motion_type",
                      custom_error_message="must be 'fixed' or a mapping"),
    ]


class GroupVelocity(DeckModel):
    velocity: Annotated[Vector, key("constant velocity of every particle of the group", "m/s")]


# 'fixed' is the plain string; anything else is one of the models.
WallMotion = _motion_union(("fixed motion", Literal["fixed"]), ("velocity motion", VelocityMotion),
                           ("oscillate motion", OscillateMotion), ("servo motion", ServoMotion))
GroupMotion = _motion_union(("fixed motion", Literal["fixed"]), ("velocity motion", GroupVelocity))

WALL_SHAPES = ["plane", "sphere", "cylinder"]


class Wall(DeckModel):
    name: Annotated[Name, key("the wall's name (columns <name>_x ... <name>_fz of timeseries.csv)", "-")]
    material: Annotated[Name, key("material of the wall (a name under materials)", "-")]
    plane: Annotated[Optional[Plane], key("an infinite plane")] = None
    sphere: Annotated[Optional[SphereShape], key("a rigid sphere (indenter, impactor)")] = None
    cylinder: Annotated[Optional[CylinderShape], key("a finite solid cylinder (supports, loading noses)")] = None
    motion: Annotated[WallMotion, key("fixed | {velocity, start} | {oscillate} | {servo[, oscillate]}", "-")] = "fixed"

    @model_validator(mode="after")
    def _one_shape(self):
        _exactly_one(self, WALL_SHAPES)
        return self

    @property
    def shape_kind(self) -> str:
        return next(k for k in WALL_SHAPES if getattr(self, k) is not None)

    @property
    def shape(self) -> Union[Plane, SphereShape, CylinderShape]:
        return getattr(self, self.shape_kind)


# ---- groups ------------------------------------------------------------------------------------

class Load(DeckModel):
    """Constant force and torque shared equally by the group's particles."""

    force: Annotated[Vector, key("total constant force on the group", "N")] = ZERO
    torque: Annotated[Vector, key("total constant torque on the group", "N m")] = ZERO


class Group(DeckModel):
    """Particles picked after generation by `region` (centre inside) or `ids`; `motion` or `load`."""

    name: Annotated[Name, key("the group's name (columns <name>_fx ... or <name>_ux ... of timeseries.csv)", "-")]
    region: Annotated[Optional[Region], key("select the particles whose centre lies inside")] = None
    ids: Annotated[Optional[Annotated[list[NonNegativeInt], Field(min_length=1)]],
                   key("select particles by id (the deck's order, from 0)", "-")] = None
    motion: Annotated[Optional[GroupMotion], key("fixed | {velocity}: moved rigidly, no rotation, forces ignored",
                                                 "-")] = None
    load: Annotated[Optional[Load], key("a constant load shared equally by the group's particles")] = None
    # Set by the loader so particle selection can report errors at this group's lines.
    _marks: MarkTable = PrivateAttr(default_factory=MarkTable)
    _path: KeyPath = PrivateAttr(default=())

    @model_validator(mode="after")
    def _one_selection_one_action(self):
        _exactly_one(self, ["region", "ids"])
        _exactly_one(self, ["motion", "load"])
        return self

    def error_at(self, subpath: KeyPath, message: str) -> DeckError:
        return self._marks.error(self._path + tuple(subpath), message)


# ---- run control -------------------------------------------------------------------------------

class ParticleDamping(DeckModel):
    translational: Annotated[DampingCoefficient, key("Cundall local damping a_T of each force component "
                                                     "(MODEL.md section 8)", "-")] = 0.0
    rotational: Annotated[DampingCoefficient, key("Cundall local damping a_R of each torque component", "-")] = 0.0


def _auto_or_seconds(value: Any):
    if value == "auto" or (isinstance(value, (int, float)) and not isinstance(value, bool)
                           and math.isfinite(value) and value > 0):
        return value if value == "auto" else float(value)
    raise ValueError(f"must be 'auto' or a positive number of seconds, got {value!r}")


class Time(DeckModel):
    end: Annotated[Positive, key("simulated time at which the run ends", "s", (1e-9, 1e4), 1e-3)]
    dt: Annotated[Union[Literal["auto"], float], PlainValidator(_auto_or_seconds),
                  key("time step: auto (MODEL.md section 6) or seconds", "s", (1e-13, 1e-2), 1e-7)] = "auto"
    rayleigh_fraction: Annotated[Fraction, key("auto dt: this fraction of the Rayleigh time", "-")] = 0.2
    bond_fraction: Annotated[Fraction, key("auto dt: this fraction of the bonds' stability limit 2/omega_max",
                                           "-")] = 0.2
    allow_unstable: Annotated[bool, Strict(), key("accept a given dt above the stable limit", "-")] = False
    max_energy_drift: Annotated[Optional[Positive], key(
        "largest accepted drift of the energy balance, as a fraction of the largest energy term; the run stops "
        "(exit 3) beyond it. Unset: 0.01 when allow_unstable is true, else not watched", "-")] = None


class ForceDrop(DeckModel):
    wall: Annotated[Name, key("the wall whose force is watched", "-")]
    fraction: Annotated[Fraction, key("stop when the force magnitude falls to this fraction of its peak", "-")]


class Stop(DeckModel):
    broken_fraction: Annotated[Optional[Fraction], key("stop when this fraction of the formed bonds has broken",
                                                       "-")] = None
    force_drop: Annotated[Optional[ForceDrop], key("stop when a wall's force has fallen from its peak")] = None


class Output(DeckModel):
    """Defaults (filled in by Deck): dir runs/<name>, sample_every = time.end / 1000,
    frames_every = time.end / 20, checkpoint_every = time.end / 10. frames_every 0 writes no frames."""

    dir: Annotated[Optional[Path], key("run directory, relative to the working directory (default runs/<name>)",
                                       "-")] = None
    sample_every: Annotated[Optional[Positive], key("interval of timeseries.csv rows (default time.end / 1000)",
                                                    "s")] = None
    frames_every: Annotated[Optional[NonNegative], key("interval of particle frames in results.h5 (default "
                                                       "time.end / 20; 0: none)", "s")] = None
    checkpoint_every: Annotated[Optional[Positive], key("interval of checkpoint.h5 refreshes (default time.end / "
                                                        "10)", "s")] = None
    paraview: Annotated[bool, Strict(), key("write the frames as ParaView files under paraview/ as well "
                                            "(docs/visualisation.md); false skips them in big studies, "
                                            "`dembond export` writes them later", "-")] = True


# ---- the deck ----------------------------------------------------------------------------------

class Deck(DeckModel):
    """A validated deck with every default resolved. `name` defaults to the file's stem."""

    format: Annotated[int, Strict(), _check(lambda x: x == 1, "1 (the only format this version reads)"),
                      key("deck format version", "-")] = 1
    name: Annotated[Optional[Name], key("run name (default: the deck file's stem)", "-")] = None
    seed: Annotated[NonNegativeInt, key("seeds every random choice (packing, scatter)", "-")] = 0
    materials: Annotated[dict[Name, Material], Field(min_length=1), key("material name -> properties")]
    interactions: Annotated[list[Interaction], key("Hertz-Mindlin parameters per unordered material pair; a pair "
                                                   "that is needed but missing is an error")] = []
    particles: Annotated[list[ParticleSource], Field(min_length=1),
                         key("particle sources, each with a material and one of list | lattice | pack | file")]
    bonds: Annotated[Optional[Bonds], key("the bonded-particle model (MODEL.md section 4); no bonds when "
                                          "absent")] = None
    walls: Annotated[list[Wall], key("rigid walls, each with a name, a material, one shape and a motion")] = []
    groups: Annotated[list[Group], key("particles selected after generation, moved or loaded")] = []
    gravity: Annotated[Vector, key("gravitational acceleration", "m/s^2")] = ZERO
    particle_damping: Annotated[ParticleDamping, key("Cundall local damping of every particle (quasi-static "
                                                     "loading)")] = Field(default_factory=ParticleDamping)
    time: Annotated[Time, key("end time and time step")]
    stop: Annotated[Optional[Stop], key("end the run early when any condition holds")] = None
    output: Annotated[Output, key("where and how often the run writes")] = Field(default_factory=Output)
    # added key: the laboratory test this run models (deck/protocol.py)
    protocol: Annotated[Optional["Protocol"], key("the laboratory test this run models, for `summarize`'s "
                                                  "engineering results")] = None
    _marks: MarkTable = PrivateAttr(default_factory=MarkTable)
    _source_path: Optional[Path] = PrivateAttr(default=None)
    _unit_warnings: list = PrivateAttr(default_factory=list)  # deck/plausible.py, set by the loader

    @model_validator(mode="after")
    def _resolve_defaults(self, info: ValidationInfo):
        if self.name is None:
            stem = (info.context or {}).get("stem")
            if stem is None:
                raise ValueError("name is required for a deck that is not read from a file")
            self.name = stem
        out, end = self.output, self.time.end
        out.dir = Path("runs") / self.name if out.dir is None else out.dir
        out.sample_every = end / 1000 if out.sample_every is None else out.sample_every
        out.frames_every = end / 20 if out.frames_every is None else out.frames_every
        out.checkpoint_every = end / 10 if out.checkpoint_every is None else out.checkpoint_every
        if self.bonds is not None and self.bonds.materials is None:
            self.bonds.materials = list(combinations_with_replacement(self.materials, 2))
        return self

    def __eq__(self, other: object) -> bool:
        # Same content; where the deck was read from does not matter.
        return isinstance(other, Deck) and self.model_dump() == other.model_dump()

    @property
    def source_path(self) -> Optional[Path]:
        return self._source_path

    @property
    def unit_warnings(self) -> list:
        """Issues of values outside their quantity's plausible range (likely unit mistakes)."""
        return self._unit_warnings

    @property
    def material_names(self) -> list[str]:
        return list(self.materials)

    def material_index(self, name: str) -> int:
        return self.material_names.index(name)

    def interaction(self, a: str, b: str) -> Interaction:
        """The interaction of the unordered material pair (a, b); KeyError if the deck has none."""
        for entry in self.interactions:
            if sorted(entry.materials) == sorted((a, b)):
                return entry
        raise KeyError(f"no interaction for material pair [{a}, {b}]")

    def error_at(self, path: KeyPath, message: str) -> DeckError:
        """A DeckError pointing at the line of `path` in the deck file."""
        return self._marks.error(path, message)


def cross_check(deck: Deck) -> list[tuple[KeyPath, str]]:
    """Problems that span sections: (key path, message) for each."""
    issues: list[tuple[KeyPath, str]] = []
    names = deck.material_names

    def known(material: str, path: KeyPath) -> bool:
        if material in names:
            return True
        issues.append((path, f"unknown material '{material}'" + (
            did_you_mean(material, names) or f" (materials: {', '.join(names)})")))
        return False

    particle_materials = [s.material for k, s in enumerate(deck.particles)
                          if known(s.material, ("particles", k, "material"))]
    wall_materials = [w.material for k, w in enumerate(deck.walls)
                      if known(w.material, ("walls", k, "material"))]

    given: dict[frozenset, int] = {}
    for k, entry in enumerate(deck.interactions):
        path = ("interactions", k, "materials")
        if all([known(m, path + (j,)) for j, m in enumerate(entry.materials)]):
            pair = frozenset(entry.materials)
            if pair in given:
                issues.append((path, f"duplicate interaction for material pair [{', '.join(entry.materials)}]"
                                     f" (first at {dotted(('interactions', given[pair]))})"))
            given.setdefault(pair, k)

    needed = [(a, b) for a, b in combinations_with_replacement(names, 2)
              if (a in particle_materials and (b in particle_materials or b in wall_materials))
              or (b in particle_materials and a in wall_materials)]
    for a, b in needed:
        if frozenset((a, b)) not in given:
            issues.append((("interactions",), f"no interaction for material pair [{a}, {b}]"))

    if deck.bonds is not None:
        for k, pair in enumerate(deck.bonds.materials):
            for j, m in enumerate(pair):
                known(m, ("bonds", "materials", k, j))
        if deck.bonds.formation_time > deck.time.end:
            issues.append((("bonds", "formation_time"),
                           f"must be within [0, time.end = {deck.time.end!r}], got {deck.bonds.formation_time!r}"))

    for section, items in (("walls", deck.walls), ("groups", deck.groups)):
        first: dict[str, int] = {}
        for k, item in enumerate(items):
            if item.name in first:
                issues.append(((section, k, "name"), f"duplicate name '{item.name}' "
                                                     f"(also {dotted((section, first[item.name]))})"))
            first.setdefault(item.name, k)

    drop = deck.stop.force_drop if deck.stop else None
    wall_names = [w.name for w in deck.walls]
    if drop is not None and drop.wall not in wall_names:
        issues.append((("stop", "force_drop", "wall"), f"unknown wall '{drop.wall}'" + (
            did_you_mean(drop.wall, wall_names) or f" (walls: {', '.join(wall_names) or 'none'})")))
    if deck.protocol is not None:
        issues += check_protocol(deck)
    return issues


from .protocol import Protocol, check_protocol  # noqa: E402  (protocol.py builds on DeckModel above)

Deck.model_rebuild()
