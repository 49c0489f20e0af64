"""Read a deck file into a validated Deck, keeping the line and column of every key for errors."""

from __future__ import annotations

import math
import re
from decimal import Decimal
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from .errors import DeckError, Issue, KeyPath, MarkTable
from .models import Deck, cross_check, did_you_mean, unsupported_features
from .plausible import unit_warnings
from .sanity import input_checks


# Input limits (docs/runs.md): far beyond any real deck, small enough that a hostile or broken file
# is refused in well under a second of parsing instead of exhausting memory. Larger particle sets
# belong in a particle file (particles[].file: CSV or HDF5).
MAX_DECK_BYTES = 2 * 1024 * 1024
MAX_DEPTH = 64  # nesting of mappings and lists; a real deck nests about 8 deep
MAX_NODES = 1_000_000  # values after alias expansion ("billion laughs" decks expand exponentially)


class _LimitError(Exception):
    def __init__(self, message: str, mark):
        super().__init__(message)
        self.message, self.mark = message, mark


class _DeckYamlLoader(yaml.SafeLoader):
    """SafeLoader that also reads YAML 1.2 floats such as 1.0e11 and 1e-5 (PyYAML wants 1.0e+11),
    and refuses nesting beyond MAX_DEPTH and alias expansion beyond MAX_NODES while composing."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0
        self._sizes: dict[int, int] = {}  # id(node) -> values in it once its aliases are expanded

    def compose_node(self, parent, index):
        event = self.peek_event()
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _LimitError(f"nested more than {MAX_DEPTH} levels deep", event.start_mark)
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
        if id(node) not in self._sizes:  # an alias is its anchor's node, already counted
            if isinstance(node, yaml.MappingNode):
                children = [n for pair in node.value for n in pair]
            else:
                children = node.value if isinstance(node, yaml.SequenceNode) else []
            size = 1 + sum(self._sizes.get(id(child), 1) for child in children)
            if size > MAX_NODES:
                raise _LimitError(f"holds more than {MAX_NODES:,} values once its aliases (*name) are expanded",
                                  node.start_mark)
            self._sizes[id(node)] = size
        return node

    def construct_object(self, node, deep=False):
        try:
            return super().construct_object(node, deep)
        except (ValueError, TypeError, OverflowError) as err:
            # a value PyYAML recognises but Python cannot build: an integer of more digits than
            # sys.get_int_max_str_digits, a timestamp of month 13
            raise yaml.constructor.ConstructorError(None, None, f"cannot read this value: {err}",
                                                    node.start_mark) from None


_FLOAT = re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                    |[-+]?(?:[0-9][0-9_]*)[eE][-+]?[0-9]+
                    |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                    |[-+]?\.(?:inf|Inf|INF)
                    |\.(?:nan|NaN|NAN))$""", re.X)

_DeckYamlLoader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != "tag:yaml.org,2002:float"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_DeckYamlLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))


def _line_col(node: yaml.Node) -> tuple[int, int]:
    return node.start_mark.line + 1, node.start_mark.column + 1


def _record_marks(loader, node, path: KeyPath, marks: dict, issues: list) -> None:
    if isinstance(node, yaml.MappingNode):
        seen = set()
        for key_node, value_node in node.value:
            child = path + (loader.construct_object(key_node, deep=True),)
            if child in seen:
                issues.append((child, f"duplicate key '{child[-1]}'"))
            seen.add(child)
            marks[child] = _line_col(key_node)
            _record_marks(loader, value_node, child, marks, issues)
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            marks[path + (index,)] = _line_col(item)
            _record_marks(loader, item, path + (index,), marks, issues)


def _parse(text: str, file: str) -> tuple[Any, MarkTable]:
    loader = None
    try:
        loader = _DeckYamlLoader(text)
        node = loader.get_single_node()
        data = loader.construct_document(node) if node is not None else None
        table = MarkTable(file, {(): _line_col(node)} if node is not None else {})
        duplicates: list = []
        if node is not None:
            _record_marks(loader, node, (), table.marks, duplicates)
    except _LimitError as err:
        raise DeckError([Issue(file, err.mark.line + 1, err.mark.column + 1, (), f"invalid deck: {err.message}")]
                        ) from None
    except yaml.reader.ReaderError as err:  # a character YAML does not allow (control characters)
        line, col = _position(text, err.position)
        code = err.character if isinstance(err.character, int) else ord(err.character)
        raise DeckError([Issue(file, line, col, (), f"invalid YAML: the control character U+{code:04X} "
                                                    f"is not allowed in a deck")]) from None
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        line, col = (mark.line + 1, mark.column + 1) if mark else (None, None)
        started = ""
        if err.context and err.context_mark and err.problem_mark and err.context_mark.line != mark.line:
            started = f" ({err.context} started at line {err.context_mark.line + 1})"
        message = f"invalid YAML: {err.problem or err.context}{started}"
        raise DeckError([Issue(file, line, col, (), message)]) from None
    finally:
        if loader is not None:
            loader.dispose()
    if duplicates:
        raise DeckError([table.issue(path, message) for path, message in duplicates])
    return data, table


# ---- pydantic errors -> deck issues ------------------------------------------------------------

_TYPE_NAMES = {
    "float_type": "a number", "float_parsing": "a number",
    "int_type": "an integer", "int_parsing": "an integer", "int_from_float": "an integer",
    "string_type": "a string", "bool_type": "true or false", "bool_parsing": "true or false",
    "list_type": "a list", "tuple_type": "a list", "path_type": "a file path",
    "dict_type": "a mapping", "model_type": "a mapping", "model_attributes_type": "a mapping",
}


def _short_repr(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _locate_in_data(error: dict, data: Any) -> tuple[KeyPath, Any]:
    """The key path in the deck that a pydantic location names, and the container of its last part.

    Pydantic locations also contain union tags and model names; only parts present in the data are kept,
    plus the name of a missing key (a missing list item points at the list) and the name of a bad tag.
    """
    loc, error_type = error["loc"], error["type"]
    node, holder, path = data, None, []
    for position, part in enumerate(loc):
        if isinstance(node, dict) and part in node:
            holder, node = node, node[part]
        elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            holder, node = node, node[part]
        elif position == len(loc) - 1 and error_type == "missing":
            holder = node
            if isinstance(part, int):
                break
        else:
            continue
        path.append(part)
    tag_key = error.get("ctx", {}).get("discriminator", "").strip("'")
    if error_type == "union_tag_invalid" and isinstance(node, dict) and tag_key in node:
        holder = node
        path.append(tag_key)
    return tuple(path), holder


def _message(error: dict, path: KeyPath, holder: Any, allowed_keys: dict) -> str:
    kind, ctx, value = error["type"], error.get("ctx", {}), error.get("input")
    if kind == "extra_forbidden":
        return f"unknown key '{path[-1]}'" + did_you_mean(path[-1], allowed_keys.get(id(holder), []))
    if kind == "missing":
        if isinstance(error["loc"][-1], int):
            return f"too few values: got {len(holder)}"
        return f"missing required key '{path[-1]}'"
    if kind in ("value_error", "assertion_error"):
        return str(ctx["error"])
    if kind in _TYPE_NAMES:
        return f"wrong type: expected {_TYPE_NAMES[kind]}, got {_short_repr(value)}"
    if kind == "finite_number":
        return f"must be a finite number, got {value!r}"
    if kind == "literal_error":
        options = re.findall(r"'([^']*)'", ctx["expected"])
        return f"expected {ctx['expected']}, got {_short_repr(value)}" + did_you_mean(value, options)
    if kind == "union_tag_invalid":
        options = re.findall(r"'([^']*)'", ctx["expected_tags"])
        return (f"unknown {ctx['discriminator'].strip(chr(39))} '{ctx['tag']}'; expected one of "
                f"{ctx['expected_tags']}" + did_you_mean(ctx["tag"], options))
    if kind == "union_tag_not_found":
        return f"missing required key {ctx['discriminator']}"
    if kind in ("too_short", "too_long") and ctx.get("actual_length") == 0:
        return "must not be empty"
    if kind in ("too_short", "too_long") and ctx.get("field_type") == "Tuple":
        return f"expected exactly {ctx.get('max_length', ctx.get('min_length'))} values, got {ctx['actual_length']}"
    return error["msg"]


def _validation_issues(err: ValidationError, data: Any, table: MarkTable, allowed_keys: dict) -> list[Issue]:
    issues = []
    for error in err.errors(include_url=False):
        path, holder = _locate_in_data(error, data)
        issue = table.issue(path, _message(error, path, holder, allowed_keys))
        if issue not in issues:  # a short vector reports each missing item; say it once
            issues.append(issue)
    return issues


def _by_position(issues: list[Issue]) -> list[Issue]:
    return sorted(issues, key=lambda i: (i.line or 0, i.col or 0))


# ---- public API --------------------------------------------------------------------------------

def _position(text: str, offset: int) -> tuple[int, int]:
    """1-based line and column of a character offset."""
    line_start = text.rfind("\n", 0, offset) + 1
    return text.count("\n", 0, offset) + 1, offset - line_start + 1


def read_deck_text(path) -> str:
    """The deck file's text; DeckError (file:line) for a file too big, not UTF-8 or holding NUL."""
    file, path = str(path), Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_DECK_BYTES:
            raise DeckError([Issue(file, None, None, (), f"the deck is {size:,} bytes, over the limit of "
                                                         f"{MAX_DECK_BYTES:,}: put large particle sets in a "
                                                         f"particle file (particles[].file, CSV or HDF5)")])
        data = path.read_bytes()
    except FileNotFoundError:
        raise DeckError([Issue(file, None, None, (), "deck file not found")]) from None
    except OSError as err:
        raise DeckError([Issue(file, None, None, (), f"cannot read deck file: {err.strerror or err}")]) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        line, col = data.count(b"\n", 0, err.start) + 1, err.start - data.rfind(b"\n", 0, err.start)
        raise DeckError([Issue(file, line, col, (), f"not UTF-8 text: byte 0x{data[err.start]:02x} cannot be "
                                                    f"decoded (save the deck as UTF-8)")]) from None
    if "\x00" in text:
        line, col = _position(text, text.index("\x00"))
        raise DeckError([Issue(file, line, col, (), "a NUL byte: a deck is text, is this a binary file?")])
    return text


def load_deck(path) -> Deck:
    """Read, validate and resolve a deck file; raise DeckError naming file, line and key of each problem."""
    file, path = str(path), Path(path)
    text = read_deck_text(path)
    data, table = _parse(text, file)
    if not isinstance(data, dict):
        raise table.error((), "the deck must be a mapping of sections (materials, particles, time, ...)")

    issues = [table.issue(p, m) for p, m in unsupported_features(table.marks)]
    context = {"deck_dir": path.parent.resolve(), "stem": path.stem, "allowed_keys": {}}
    try:
        deck = Deck.model_validate(data, context=context)
    except ValidationError as err:
        raise DeckError(_by_position(_validation_issues(err, data, table, context["allowed_keys"]) + issues))
    issues += [table.issue(p, m) for p, m in cross_check(deck) + input_checks(deck)]
    if issues:
        raise DeckError(_by_position(issues))

    deck._marks, deck._source_path = table, path
    deck._unit_warnings = unit_warnings(deck, table)
    for index, group in enumerate(deck.groups):
        group._marks, group._path = table, ("groups", index)
    return deck


class _ResolvedDumper(yaml.SafeDumper):
    """Block style, except short lists of numbers or names (vectors, material pairs) on one line."""


def _represent_list(dumper, items):
    flat = all(not isinstance(item, (list, dict)) for item in items)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", items, flow_style=flat)


def _represent_float(dumper, value):
    # Large numbers in exponent form (2.1e+11, not 210000000000.0), shortest digits that round-trip.
    if math.isfinite(value) and abs(value) >= 1e6:
        mantissa, exponent = format(Decimal(repr(value)).normalize(), "e").split("e")
        text = f"{mantissa if '.' in mantissa else mantissa + '.0'}e{exponent}"
        return dumper.represent_scalar("tag:yaml.org,2002:float", text)
    return dumper.represent_float(value)


_ResolvedDumper.add_representer(list, _represent_list)
_ResolvedDumper.add_representer(float, _represent_float)


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {key: _plain(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(item) for item in value]
    if isinstance(value, Path):
        return str(value)
    return value


def resolved_yaml(deck: Deck) -> str:
    """The deck with every default filled in, in DECK.md key order; load_deck reads it back equal."""
    data = _plain(deck.model_dump(exclude_none=True))
    return yaml.dump(data, Dumper=_ResolvedDumper, sort_keys=False, allow_unicode=True)
