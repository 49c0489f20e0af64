"""Checks of values that validate one by one but cannot make a meaningful run (run after cross_check).

- name: it names the run directory (runs/<name>), so it must be one safe file name: no path
  separator, not '.' or '..', no control character, at most 255 bytes.
- bonds.contact_radius_factor: a bond forms between particles closer than factor x (R_i + R_j)
  (MODEL.md, bond formation); below 1 only particles overlapping by more than (1 - factor) of their
  radii would bond, which a relaxed specimen never has: zero bonds, silently.
- time.end below one time step (a given dt; dt: auto is checked once the engine has chosen it).
"""

from __future__ import annotations

from .errors import KeyPath

MAX_NAME_BYTES = 255  # the longest file name Linux, macOS and Windows file systems take


def name_problem(name: str) -> str | None:
    if any(sep in name for sep in ("/", "\\")):
        return f"must be a plain file name (it names the run directory runs/<name>), got {name!r}: no '/' or '\\'"
    if name in (".", ".."):
        return f"must be a plain file name (it names the run directory runs/<name>), got {name!r}"
    if any(ord(c) < 32 or ord(c) == 127 for c in name):
        return f"must not hold control characters, got {name!r}"
    if len(name.encode("utf-8")) > MAX_NAME_BYTES:
        return f"must be at most {MAX_NAME_BYTES} bytes long (it names a directory)"
    return None


def input_checks(deck) -> list[tuple[KeyPath, str]]:
    issues: list[tuple[KeyPath, str]] = []
    problem = name_problem(deck.name)
    if problem:
        issues.append((("name",), problem))
    if deck.bonds is not None and deck.bonds.contact_radius_factor < 1.0:
        issues.append((("bonds", "contact_radius_factor"),
                       f"must be >= 1, got {deck.bonds.contact_radius_factor!r}: bonds form between particles "
                       f"closer than contact_radius_factor x (R_i + R_j), so below 1 only particles overlapping "
                       f"by more than that would bond (usually none); use 1 to 1.2"))
    dt = deck.time.dt
    if dt != "auto" and deck.time.end < dt:
        issues.append((("time", "end"), f"time.end = {deck.time.end!r} s is shorter than one time step "
                                        f"(time.dt = {dt!r} s): the run would do nothing"))
    return issues
