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

    return AfterValidator(validate)


def _unit_vector(value, info: ValidationInfo):
    norm = math.sqrt(sum(c * c for c in value))
    if abs(norm - 1.0) > UNIT_TOLERANCE:
        hint = ""
        if norm > 0:
            hint = "; did you mean [" + ", ".join(f"{c / norm:.12g}" for c in value) + "]?"
        raise ValueError(f"{info.field_name} must be a unit vector (|n| = {round(norm, 12)!r}){hint}")
    return value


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
    density: Positive
    youngs_modulus: Positive
    poisson_ratio: Annotated[Number, _check(lambda x: -1 < x < 0.5, "in (-1, 0.5)")]


class Interaction(DeckModel):
    """Hertz-Mindlin parameters of one unordered material pair; restitution 0 is allowed."""

    materials: MaterialPair
    restitution: Annotated[Number, _check(lambda x: 0 <= x <= 1, "in [0, 1]")]
    friction: NonNegative
    rolling_friction: NonNegative = 0.0


# ---- regions and particle sources --------------------------------------------------------------

class Box(DeckModel):
    min: Vector
    max: Vector

    @model_validator(mode="after")
    def _min_below_max(self):
        for axis, lo, hi in zip("xyz", self.min, self.max):
            if not lo < hi:
                raise ValueError(f"min must be < max in every component ({axis}: {lo!r} >= {hi!r})")
        return self


class RegionCylinder(DeckModel):
    """From `base` along the unit `axis` for `height`."""

    base: Vector
    axis: UnitVector
    radius: Positive
    height: Positive


class RegionSphere(DeckModel):
    """The ball of `radius` around `center`."""

    center: Vector
    radius: Positive


class Region(DeckModel):
    box: Optional[Box] = None
    cylinder: Optional[RegionCylinder] = None
    sphere: Optional[RegionSphere] = None

    @model_validator(mode="after")
    def _one_shape(self):
        _exactly_one(self, ["box", "cylinder", "sphere"])
        return self


class ConstantRadius(DeckModel):
    distribution: Literal["constant"]
    value: Positive


class _BoundedRadius(DeckModel):
    min: Positive
    max: Positive

    @model_validator(mode="after")
    def _min_not_above_max(self):
        if self.min > self.max:
            raise ValueError(f"min must be <= max ({self.min!r} > {self.max!r})")
        return self


class UniformRadius(_BoundedRadius):
    distribution: Literal["uniform"]


class NormalRadius(_BoundedRadius):
    distribution: Literal["normal"]
    mean: Positive
    std: NonNegative


class LognormalRadius(_BoundedRadius):
    distribution: Literal["lognormal"]
    median: Positive
    sigma: NonNegative


RadiusDistribution = Annotated[
    Union[ConstantRadius, UniformRadius, NormalRadius, LognormalRadius],
    Field(discriminator="distribution"),
]


class ListItem(DeckModel):
    """One particle; force and torque are constant external loads."""

    position: Vector
    radius: Positive
    velocity: Vector = ZERO
    angular_velocity: Vector = ZERO
    force: Vector = ZERO
    torque: Vector = ZERO


# A module-level alias: inside ParticleSource the name `list` is the field.
ParticleList = Annotated[list[ListItem], Field(min_length=1)]


class Lattice(DeckModel):
    """`spacing` is the nearest-neighbour centre distance; default 2 * radius (touching spheres)."""

    kind: Literal["sc", "fcc", "hcp"]
    region: Region
    radius: Positive
    spacing: Optional[Positive] = None

    @model_validator(mode="after")
    def _default_spacing(self):
        if self.spacing is None:
            self.spacing = 2.0 * self.radius
        return self


class Pack(DeckModel):
    region: Region
    radius: RadiusDistribution
    solid_fraction: Annotated[Number, _check(lambda x: 0 < x < 1, "in (0, 1)")]


class ParticleSource(DeckModel):
    """Exactly one of list | lattice | pack | file; `file` is resolved against the deck's folder."""

    material: Name
    list: Optional[ParticleList] = None
    lattice: Optional[Lattice] = None
    pack: Optional[Pack] = None
    file: Optional[Path] = None
    # Added to DECK.md's keys: an initial velocity given to every particle of the source (on top of
    # a list item's or file's own), e.g. an agglomerate thrown at a wall.
    velocity: Vector = ZERO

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
    normal: DampingCoefficient = 0.7
    tangential: DampingCoefficient = 0.1


class UniformScatter(DeckModel):
    """Values drawn uniformly in nominal * (1 +/- range)."""

    distribution: Literal["uniform"]
    range: DampingCoefficient


class WeibullScatter(DeckModel):
    distribution: Literal["weibull"]
    modulus: Positive


ScatterDistribution = Annotated[Union[UniformScatter, WeibullScatter], Field(discriminator="distribution")]


class Scatter(DeckModel):
    strength: Optional[ScatterDistribution] = None
    stiffness: Optional[ScatterDistribution] = None


class Bonds(DeckModel):
    """Bond radius: radius_ratio * min(R_i, R_j), or an absolute `radius`; radius_ratio 1.0 if neither.

    `materials` defaults to every unordered pair of the deck's materials (filled in by Deck).
    """

    formation_time: NonNegative = 0.0
    contact_radius_factor: Positive = 1.1
    radius_ratio: Optional[Positive] = None
    radius: Optional[Positive] = None
    normal_stiffness: Positive
    shear_stiffness: Positive
    normal_strength: Strength
    shear_strength: Strength
    damping: BondDamping = Field(default_factory=BondDamping)
    materials: Optional[list[MaterialPair]] = None
    scatter: Optional[Scatter] = None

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

    point: Vector
    normal: UnitVector


class SphereShape(DeckModel):
    center: Vector
    radius: Positive


class CylinderShape(DeckModel):
    """Finite cylinder centred at `center`, `length` along the unit `axis`."""

    center: Vector
    axis: UnitVector
    radius: Positive
    length: Positive


class VelocityMotion(DeckModel):
    """Constant velocity from time `start` (default 0); fixed before it."""

    velocity: Vector
    start: NonNegative = 0.0


class Oscillation(DeckModel):
    amplitude: Vector
    frequency: Positive


class OscillateMotion(DeckModel):
    oscillate: Oscillation


class Servo(DeckModel):
    axis: UnitVector
    force: Number
    max_speed: Positive


class ServoMotion(DeckModel):
    """Servo control along `servo.axis`; with `oscillate` the wall also oscillates (fretting: a
    servo-held normal load and a tangential stroke). The combination is an added key."""

    servo: Servo
    oscillate: Optional[Oscillation] = None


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
    velocity: Vector


# 'fixed' is the plain string; anything else is one of the models.
WallMotion = _motion_union(("fixed motion", Literal["fixed"]), ("velocity motion", VelocityMotion),
                           ("oscillate motion", OscillateMotion), ("servo motion", ServoMotion))
GroupMotion = _motion_union(("fixed motion", Literal["fixed"]), ("velocity motion", GroupVelocity))

WALL_SHAPES = ["plane", "sphere", "cylinder"]


class Wall(DeckModel):
    name: Name
    material: Name
    plane: Optional[Plane] = None
    sphere: Optional[SphereShape] = None
    cylinder: Optional[CylinderShape] = None
    motion: WallMotion = "fixed"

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

    force: Vector = ZERO
    torque: Vector = ZERO


class Group(DeckModel):
    """Particles picked after generation by `region` (centre inside) or `ids`; `motion` or `load`."""

    name: Name
    region: Optional[Region] = None
    ids: Optional[Annotated[list[NonNegativeInt], Field(min_length=1)]] = None
    motion: Optional[GroupMotion] = None
    load: Optional[Load] = None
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
    translational: DampingCoefficient = 0.0
    rotational: DampingCoefficient = 0.0


def _auto_or_seconds(value: Any):
    if value == "auto" or (isinstance(value, (int, float)) and not isinstance(value, bool)
                           and math.isfinite(value) and value > 0):
        return value if value == "auto" else float(value)
    raise ValueError(f"must be 'auto' or a positive number of seconds, got {value!r}")


class Time(DeckModel):
    end: Positive
    dt: Annotated[Union[Literal["auto"], float], PlainValidator(_auto_or_seconds)] = "auto"
    rayleigh_fraction: Fraction = 0.2
    bond_fraction: Fraction = 0.2
    allow_unstable: Annotated[bool, Strict()] = False
    max_energy_drift: Optional[Positive] = Field(
        None, description="largest accepted drift of the energy balance, as a fraction of the largest energy "
                          "term; the run stops (exit 3) beyond it. Unset: 0.01 when allow_unstable is true, "
                          "else not watched", json_schema_extra={"unit": "-"})


class ForceDrop(DeckModel):
    wall: Name
    fraction: Fraction


class Stop(DeckModel):
    broken_fraction: Optional[Fraction] = None
    force_drop: Optional[ForceDrop] = None


class Output(DeckModel):
    """Defaults (filled in by Deck): dir runs/<name>, sample_every = time.end / 1000,
    frames_every = time.end / 20, checkpoint_every = time.end / 10. frames_every 0 writes no frames."""

    dir: Optional[Path] = None
    sample_every: Optional[Positive] = None
    frames_every: Optional[NonNegative] = None
    checkpoint_every: Optional[Positive] = None


# ---- the deck ----------------------------------------------------------------------------------

class Deck(DeckModel):
    """A validated deck with every default resolved. `name` defaults to the file's stem."""

    format: Annotated[int, Strict(), _check(lambda x: x == 1, "1 (the only format this version reads)")] = 1
    name: Optional[Name] = None
    seed: NonNegativeInt = 0
    materials: Annotated[dict[Name, Material], Field(min_length=1)]
    interactions: list[Interaction] = []
    particles: Annotated[list[ParticleSource], Field(min_length=1)]
    bonds: Optional[Bonds] = None
    walls: list[Wall] = []
    groups: list[Group] = []
    gravity: Vector = ZERO
    particle_damping: ParticleDamping = Field(default_factory=ParticleDamping)
    time: Time
    stop: Optional[Stop] = None
    output: Output = Field(default_factory=Output)
    protocol: Optional["Protocol"] = None  # added key: the laboratory test this run models (deck/protocol.py)
    _marks: MarkTable = PrivateAttr(default_factory=MarkTable)
    _source_path: Optional[Path] = PrivateAttr(default=None)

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
