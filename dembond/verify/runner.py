"""Run verification cases and collect their rows; `dembond verify` and the tests call this."""

from __future__ import annotations

import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

from .case import MODEL_IDENTITY, Recorder, Row, all_cases


class UnknownCaseError(ValueError):
    pass


@dataclass
class CaseResult:
    name: str
    title: str
    group: str
    source: str
    proves: str
    elapsed_s: float
    rows: list = field(default_factory=list)
    figures: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    error: str | None = None

    @property
    def passed(self):
        return self.error is None and bool(self.rows) and all(r.passed for r in self.rows)


def select(names=None, quick=False):
    """The cases to run: the named ones (in the given order), else the quick subset, else all."""
    cases = all_cases()
    if names:
        unknown = [n for n in names if n not in cases]
        if unknown:
            raise UnknownCaseError(f"unknown case {', '.join(unknown)}; the cases are: {', '.join(cases)}")
        return [cases[n] for n in names]
    return [c for c in cases.values() if c.quick or not quick]


def run_case(case, work_dir: Path) -> CaseResult:
    """Run one case; an exception becomes a failing row, so that a report always says what broke."""
    rec = Recorder(case.name, Path(work_dir) / case.name)
    started = time.monotonic()
    error = None
    try:
        case.run(rec)
    except Exception as err:  # noqa: BLE001 - reported as the case's failure (a broken engine, a bad deck)
        error = f"{type(err).__name__}: {err}"
        rec.notes.append(traceback.format_exc())
        rec.rows.append(Row(case.name, "case ran to the end (1 = yes)", 0.0, 1.0, 0.0, "abs", error, MODEL_IDENTITY))
    return CaseResult(case.name, case.title, case.group, case.source, case.proves, time.monotonic() - started,
                      rec.rows, rec.figures, rec.notes, error)


def run_cases(cases, work_dir: Path, echo=None) -> list[CaseResult]:
    results = []
    for case in cases:
        result = run_case(case, work_dir)
        if echo is not None:
            failed = sum(not r.passed for r in result.rows)
            status = "pass" if result.passed else f"FAIL ({failed} of {len(result.rows)} rows)"
            echo(f"  {case.name:<24} {len(result.rows):4d} rows  {result.elapsed_s:7.1f} s  {status}")
        results.append(result)
    return results


def verify(out_dir: Path, names=None, quick=False, argv=(), echo=print) -> list[CaseResult]:
    """Run the selected cases, print their table, write verify.json, verify.md and figures/."""
    from . import report

    out_dir = Path(out_dir)
    cases = select(names, quick)
    out_dir.mkdir(parents=True, exist_ok=True)
    meta = report.machine_and_code(list(argv))
    meta.update(quick=quick, cases_requested=list(names or []))
    if meta["test_fault"]:
        echo(f"warning: {report.FAULT_ENV}={meta['test_fault']}: a planted physics error is active")
    echo(f"dembond verify: {len(cases)} cases{' (quick)' if quick else ''}, writing {out_dir}")
    started = time.monotonic()
    results = run_cases(cases, out_dir / "work", echo=echo)
    meta["total_time_s"] = time.monotonic() - started
    echo("")
    echo(report.terminal_table(results))
    figures = report.write_figures(out_dir, results)
    report.write_json(out_dir / "verify.json", meta, results)
    report.write_markdown(out_dir / "verify.md", meta, results, figures)
    rows = [row for r in results for row in r.rows]
    failed = sum(not row.passed for row in rows)
    echo("")
    echo(f"{'PASS' if failed == 0 else 'FAIL'}: {len(rows) - failed} of {len(rows)} rows passed in "
         f"{len(results)} cases ({meta['total_time_s']:.0f} s); report {out_dir / 'verify.md'}"
         + ("" if figures is not None else " (no figures: matplotlib is not installed)"))
    return results
