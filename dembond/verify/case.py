"""Verification cases: a scene run through the engine, its quantities checked against references.

A case is written once, as a function decorated with `@case(...)` in dembond/verify/cases/. It
builds its decks, runs them, and records one Row per checked quantity through the Recorder it is
given (expected value, its source, the tolerance, and what kind of reference it is), plus figures
where a curve says more than a number. `dembond verify` and the test suite
(tests/validation/test_verify_cases.py) both run these same functions.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

# What a row's expected value is.
CLOSED_FORM = "closed form"
PAPER_CURVE = "paper's published result"
MODEL_IDENTITY = "model identity"
ORDER = "order of convergence"
DECK_TARGET = "deck target"


@dataclass
class Row:
    """One checked quantity. check: 'rel' |got/expected - 1| <= tol; 'abs' |got - expected| <= tol;
    'max' got <= tol (expected is the ideal value, usually 0); 'range' low <= got <= high."""
    case: str
    quantity: str
    got: float
    expected: float | None
    tolerance: float | None
    check: str
    source: str
    reference: str
    low: float | None = None
    high: float | None = None
    error: float | None = None
    passed: bool = False

    def __post_init__(self):
        self.got = float(self.got)
        if self.check == "rel":
            self.error = self.got / self.expected - 1.0 if self.expected else math.inf
            self.passed = abs(self.error) <= self.tolerance
        elif self.check == "abs":
            self.error = self.got - self.expected
            self.passed = abs(self.error) <= self.tolerance
        elif self.check == "max":
            self.error = self.got - (self.expected or 0.0)
            self.passed = self.got <= self.tolerance
        elif self.check == "range":
            self.error = None if not self.expected else self.got / self.expected - 1.0
            self.passed = self.low <= self.got <= self.high
        else:
            raise ValueError(f"unknown check {self.check!r}")
        if not math.isfinite(self.got):
            self.passed = False

    def tolerance_text(self):
        if self.check == "rel":
            return f"rel {self.tolerance:.2g}"
        if self.check == "abs":
            return f"abs {self.tolerance:.2g}"
        if self.check == "max":
            return f"<= {self.tolerance:.3g}"
        return f"[{self.low:.3g}, {self.high:.3g}]"

    def as_dict(self):
        return asdict(self)


@dataclass
class Figure:
    """A plot the report draws: series are dicts (label, x, y, style 'line' | 'points' | 'dashed' for a
    theory line | 'paper' for a published curve)."""
    name: str
    title: str
    xlabel: str
    ylabel: str
    series: list = field(default_factory=list)
    logx: bool = False
    logy: bool = False

    def add(self, label, x, y, style="line"):
        self.series.append({"label": label, "x": [float(v) for v in x], "y": [float(v) for v in y],
                            "style": style})
        return self


class Recorder:
    """What a running case writes to: rows, figures, a scratch directory for its decks and runs."""

    def __init__(self, case_name, work_dir: Path):
        self.case = case_name
        self.work_dir = Path(work_dir)
        self.work_dir.mkdir(parents=True, exist_ok=True)
        self.rows: list[Row] = []
        self.figures: list[Figure] = []
        self.notes: list[str] = []

    def rel(self, quantity, got, expected, tol, source, reference=CLOSED_FORM):
        return self._add(Row(self.case, quantity, got, expected, tol, "rel", source, reference))

    def abs(self, quantity, got, expected, tol, source, reference=CLOSED_FORM):
        return self._add(Row(self.case, quantity, got, expected, tol, "abs", source, reference))

    def at_most(self, quantity, got, bound, source, reference=CLOSED_FORM, ideal=0.0):
        return self._add(Row(self.case, quantity, got, ideal, bound, "max", source, reference))

    def within(self, quantity, got, low, high, source, reference=CLOSED_FORM, expected=None):
        return self._add(Row(self.case, quantity, got, expected, None, "range", source, reference, low, high))

    def figure(self, name, title, xlabel, ylabel, **kwargs):
        fig = Figure(f"{self.case}-{name}", title, xlabel, ylabel, **kwargs)
        self.figures.append(fig)
        return fig

    def note(self, text):
        self.notes.append(text)

    def _add(self, row):
        self.rows.append(row)
        return row


@dataclass(frozen=True)
class Case:
    name: str
    title: str
    group: str
    source: str        # the case's main reference
    proves: str        # one sentence: what a pass shows
    run: Callable[[Recorder], None]
    quick: bool        # part of `dembond verify --quick`
    slow: bool         # marked slow in the test suite


CASES: dict[str, Case] = {}


def case(name, *, title, group, source, proves, quick=False, slow=False):
    """Register the decorated function as a verification case."""
    def register(fn):
        if name in CASES:
            raise ValueError(f"verification case {name!r} defined twice")
        CASES[name] = Case(name, title, group, source, proves, fn, quick, slow)
        return fn
    return register


def all_cases():
    """Every registered case, in definition order (importing the case modules registers them)."""
    from . import cases  # noqa: F401  (registers)

    return dict(CASES)
