"""The deck key reference, read from the pydantic models so it cannot drift from what is accepted.

Every key documents itself with `key(meaning, unit, ...)` in deck/models.py; this module walks the
models into a flat list of entries (path, type, default, unit, range, meaning) for `dembond keys`
and docs/deck.md (written by `python -m dembond.deck.reference`).
"""

from __future__ import annotations

import math
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Optional, Union

from pydantic import AfterValidator, BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from .models import Deck

DICT_KEY = "<name>"  # a path part that stands for any key of a mapping (materials.<name>.density)


@dataclass(frozen=True)
class KeyEntry:
    path: tuple           # ("bonds", "normal_stiffness"); "[]" marks a list item, DICT_KEY a mapping key
    kind: str             # "number", "[x, y, z]", "one of ...", "section", ...
    default: str          # "required" or the default as YAML would show it
    unit: Optional[str]   # None: not given (a defect the tests catch); "" for a section
    allowed: str          # the accepted range, from the field's validators ("" if any value of the kind)
    meaning: Optional[str]
    plausible: Optional[tuple]  # (lo, hi) of |value| the unit guard accepts without a warning
    section: bool         # a mapping or list of mappings: its keys are entries of their own
    variant: str = ""     # for keys of one member of a union: which (e.g. "distribution: normal")

    @property
    def dotted(self) -> str:
        text = ""
        for part in self.path:
            text += part if part == "[]" or not text else "." + part
        return text


def _strip_annotated(tp):
    metadata = []
    while typing.get_origin(tp) is typing.Annotated:
        tp, *extra = typing.get_args(tp)
        metadata += extra
    return tp, metadata


def _is_union(tp) -> bool:
    return typing.get_origin(tp) in (Union, types.UnionType)


def _requirements(metadata) -> list[str]:
    found = []
    for item in metadata:
        if isinstance(item, AfterValidator) and hasattr(item.func, "requirement"):
            found.append(item.func.requirement)
        if isinstance(item, FieldInfo):
            found += _requirements(item.metadata)
    return found


def _describe(tp) -> tuple[str, list[str], list]:
    """(kind, allowed ranges, nested models) of an annotation, Optional and Annotated unwrapped."""
    tp, metadata = _strip_annotated(tp)
    allowed = _requirements(metadata)
    if _is_union(tp):
        members = [m for m in typing.get_args(tp) if m is not type(None)]
        if len(members) == 1:
            kind, more, models = _describe(members[0])
            return kind, allowed + more, models
        kinds, models = [], []
        for member in members:
            kind, more, nested = _describe(member)
            kinds.append(kind)
            allowed += more
            models += nested
        return " | ".join(dict.fromkeys(kinds)), allowed, models
    origin = typing.get_origin(tp)
    if origin is Literal:
        return "one of " + ", ".join(str(v) for v in typing.get_args(tp)), allowed, []
    if origin is tuple:
        args = typing.get_args(tp)
        inner, more, _ = _describe(args[0])
        allowed += more
        if len(args) == 3 and inner == "number":
            return "[x, y, z]", allowed, []
        return f"[{', '.join(['a'] * len(args))}] ({inner})" if inner != "string" else "[name, name]", allowed, []
    if origin is list:
        inner, more, models = _describe(typing.get_args(tp)[0])
        return f"list of {inner}", allowed + more, models
    if origin is dict:
        inner, more, models = _describe(typing.get_args(tp)[1])
        return f"mapping of name -> {inner}", allowed + more, models
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return "mapping", allowed, [tp]
    names = {float: "number", int: "integer", str: "string", bool: "true or false", Path: "file path"}
    return names.get(tp, getattr(tp, "__name__", str(tp))), allowed, []


def _default_text(field: FieldInfo) -> str:
    if field.default_factory is not None:
        return "(the section's defaults)"
    if field.default is PydanticUndefined:
        return "required"
    value = field.default
    if value is None:
        return "none"
    if isinstance(value, tuple):
        return "[" + ", ".join(_number(v) for v in value) + "]"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return _number(value)
    if isinstance(value, list):
        return "[]"
    return str(value)


def _number(value) -> str:
    return f"{value:g}" if isinstance(value, float) and math.isfinite(value) else str(value)


def _variant(model) -> str:
    """For a member of a discriminated union, the tag that selects it ('distribution: normal')."""
    tag = model.model_fields.get("distribution")
    if tag is not None:
        return "distribution: " + ", ".join(typing.get_args(_strip_annotated(tag.annotation)[0]))
    return ""


def _walk(model, prefix: tuple, entries: list, variant: str = "") -> None:
    for name, field in model.model_fields.items():
        tp = field.annotation
        kind, allowed, models = _describe(tp)
        allowed = _requirements(field.metadata) + allowed
        if "a unit vector" in allowed:
            kind, allowed = "unit vector [x, y, z]", [a for a in allowed if a != "a unit vector"]
        extra = field.json_schema_extra if isinstance(field.json_schema_extra, dict) else {}
        base, _ = _strip_annotated(tp)
        container = [a for a in (typing.get_args(base) if _is_union(base) else (base,)) if a is not type(None)]
        origin = typing.get_origin(_strip_annotated(container[0])[0]) if container else None
        path = prefix + (name,)
        if origin is list and models:
            path_items = path + ("[]",)
        elif origin is dict and models:
            path_items = path + (DICT_KEY,)
        else:
            path_items = path
        entries.append(KeyEntry(path, kind, _default_text(field), extra.get("unit"), "; ".join(allowed),
                                field.description, extra.get("plausible"), bool(models), variant))
        seen = set()
        for nested in models:
            if nested in seen:
                continue
            seen.add(nested)
            _walk(nested, path_items, entries, _variant(nested) if len(models) > 1 else "")


def key_entries() -> list[KeyEntry]:
    """Every key of the deck, sections before their keys, in the models' order."""
    entries: list[KeyEntry] = []
    _walk(Deck, (), entries)
    merged: dict[tuple, KeyEntry] = {}
    for entry in entries:  # a key shared by several union members (min of uniform/normal/...) once
        old = merged.get(entry.path)
        tag_key = entry.path[-1] == "distribution"
        if old is None or not ((old.variant or tag_key) and entry.variant):
            merged.setdefault(entry.path, entry)
            continue
        tag = entry.variant.split(": ", 1)[1]
        if tag_key:  # the tag itself: every choice, each with its meaning
            first = old.meaning if old.kind.count(",") else f"{old.variant.split(': ', 1)[1]}: {old.meaning}"
            merged[entry.path] = KeyEntry(**{**old.__dict__, "kind": old.kind + ", " + tag, "variant": "",
                                             "meaning": f"{first}; {tag}: {entry.meaning}"})
        else:
            merged[entry.path] = KeyEntry(**{**old.__dict__, "variant": old.variant + ", " + tag})
    return list(merged.values())


def _normal(part: str) -> str:
    return part.rstrip("]").rstrip("[") if part.endswith("[]") else part


def find_keys(query: str) -> list[KeyEntry]:
    """The entries a dotted query names: the key itself and, for a section, the keys below it.

    List items and mapping keys may be written or left out: particles.pack.radius,
    particles[0].pack.radius and materials.steel.density all work."""
    parts = [p for p in query.replace("[", ".[").split(".") if p and not p.startswith("[")]
    found = []
    for entry in key_entries():
        names = [p for p in entry.path if p != "[]"]
        if _matches(names, parts):
            found.append(entry)
    return found


def _matches(names: list, parts: list) -> bool:
    """Whether parts name a prefix of names (a DICT_KEY part matches any word, or may be left out)."""
    if not parts:
        return True
    if not names:
        return False
    if names[0] == DICT_KEY:
        return _matches(names[1:], parts[1:]) or _matches(names[1:], parts)
    return names[0] == parts[0] and _matches(names[1:], parts[1:])


def format_entry(entry: KeyEntry) -> str:
    lines = [entry.dotted + (f"  ({entry.variant})" if entry.variant else "")]
    lines.append(f"    {entry.meaning}")
    facts = [entry.kind]
    if entry.unit and entry.unit != "-":
        facts.append(f"unit {entry.unit}")
    if entry.allowed:
        facts.append(entry.allowed)
    facts.append(f"default {entry.default}")
    if entry.plausible:
        facts.append(f"warns outside {_number(entry.plausible[0])} to {_number(entry.plausible[1])}")
    lines.append("    " + "; ".join(facts))
    return "\n".join(lines)


def markdown_reference() -> str:
    """docs/deck.md's key table (regenerate with `python -m dembond.deck.reference > docs/deck.md`)."""
    out = [MARKDOWN_HEAD]
    for entry in key_entries():
        unit = entry.unit if entry.unit not in (None, "", "-") else ""
        allowed = "; ".join(a for a in (entry.allowed, f"warns outside {_number(entry.plausible[0])} to "
                                        f"{_number(entry.plausible[1])}" if entry.plausible else "") if a)
        meaning = (entry.meaning or "") + (f" ({entry.variant})" if entry.variant else "")
        name = f"**`{entry.dotted}`**" if entry.section else f"`{entry.dotted}`"
        cells = [name, entry.kind, entry.default, unit, allowed, meaning]
        out.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(out) + "\n"


MARKDOWN_HEAD = """# Deck reference

<!-- Generated from dembond/deck/models.py by `python -m dembond.deck.reference > docs/deck.md`;
     tests/unit/test_reference.py fails when this file is out of date. Edit the models, not this file. -->

A deck is one YAML file. Every value is SI (metres, kilograms, seconds, pascals, newtons, radians).
Unknown keys are an error with a "did you mean" hint; a key marked `required` must be given; relative
`file` paths are read from the deck's folder, `output.dir` from the working directory.
`dembond keys [PATH]` prints the same reference on the terminal, `dembond validate DECK` the deck
with every default filled in. An example of every section is in [the deck tour](deck-tour.md); the
example decks are in `configs/`.

In a path, `[]` is an item of a list and `<name>` a key of your choosing. "warns outside" is the
plausible range of the unit guard: a value outside it is accepted with a warning that names the key
and the likely unit mistake (`70 Pa: did you mean 70 GPa = 7e+10?`).

| key | type | default | unit | allowed | meaning |
|---|---|---|---|---|---|"""


if __name__ == "__main__":
    print(markdown_reference(), end="")
