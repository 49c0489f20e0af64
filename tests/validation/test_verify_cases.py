"""The verification cases (dembond/verify/cases/) as tests, and `dembond verify` itself.

Every case is written once, in the package: its decks, the quantities it measures from the runs,
the expected values with their sources and the tolerances (docs/verification.md lists them).
`dembond verify` runs those same functions; here every row of every case must pass. The heavy
cases are marked slow. Then the command: its exit codes and report files, and two planted physics
errors (DEMBOND_TEST_FAULT, read once when dembond.engine.materials is imported, so those runs are
separate processes) that must make exactly the rows that depend on them fail.
"""

import json
import os
import subprocess
import sys

import pytest
from click.testing import CliRunner

from dembond.cli import main
from dembond.verify.case import all_cases
from dembond.verify.runner import run_case

CASES = all_cases()


@pytest.mark.parametrize("name", [pytest.param(name, marks=pytest.mark.slow) if case.slow else name
                                  for name, case in CASES.items()])
def test_case(tmp_path, name):
    result = run_case(CASES[name], tmp_path)
    assert result.error is None, result.notes[-1]
    failed = [row for row in result.rows if not row.passed]
    assert result.rows and not failed, "\n".join(
        f"{row.quantity}: got {row.got:.6g}, expected {row.expected}, {row.tolerance_text()} ({row.source})"
        for row in failed)


def test_every_case_names_its_source_and_has_rows_with_tolerances():
    for case in CASES.values():
        assert case.source and case.proves and case.title and case.run.__doc__, case.name
    assert any(c.quick for c in CASES.values()) and any(not c.quick for c in CASES.values())


def test_verify_command_writes_the_report(tmp_path):
    out = tmp_path / "report"
    done = CliRunner().invoke(main, ["verify", "--case", "chung-ooi-3", "--case", "bond-break-time", "-o", str(out)])
    assert done.exit_code == 0, done.output
    assert "PASS: 18 of 18 rows passed in 2 cases" in done.output
    report = json.loads((out / "verify.json").read_text())
    assert report["passed"] is True and [c["name"] for c in report["cases"]] == ["chung-ooi-3", "bond-break-time"]
    assert report["meta"]["git_commit"] and report["meta"]["dembond_version"] and report["meta"]["test_fault"] is None
    assert all(c["elapsed_s"] > 0 for c in report["cases"])
    row = report["rows"][0]
    assert {"case", "quantity", "expected", "got", "error", "tolerance", "check", "source", "reference",
            "passed"} <= set(row)
    text = (out / "verify.md").read_text()
    assert "**PASS**: 2 cases, 18 checked quantities, 0 failed." in text
    assert "figures/chung-ooi-3-restitution.png" in text and (out / "figures" / "chung-ooi-3-restitution.png").is_file()


def test_verify_command_rejects_an_unknown_case(tmp_path):
    done = CliRunner().invoke(main, ["verify", "--case", "chung-ooi-9", "-o", str(tmp_path)])
    assert done.exit_code == 2 and "unknown case chung-ooi-9" in done.output


def _verify_with_fault(tmp_path, fault, cases):
    env = dict(os.environ, DEMBOND_TEST_FAULT=fault)
    args = [sys.executable, "-c", "from dembond.cli import main; main()", "verify", "-o", str(tmp_path)]
    for name in cases:
        args += ["--case", name]
    done = subprocess.run(args, env=env, capture_output=True, text=True, timeout=600)
    report = json.loads((tmp_path / "verify.json").read_text())
    return done, report


@pytest.mark.parametrize("fault, broken, intact", [
    # friction along the slip: every sliding oblique impact (test 4) is wrong, frictionless test 3 is not
    ("friction-sign", "chung-ooi-4", "chung-ooi-3"),
    # damping that adds energy: every restitution below 1 is wrong, the frictional test 4 at e = 0.98 too
    ("damping-sign", "chung-ooi-3", "bond-break-time"),
])
def test_a_planted_physics_error_fails_the_rows_that_depend_on_it(tmp_path, fault, broken, intact):
    done, report = _verify_with_fault(tmp_path, fault, [broken, intact])
    assert done.returncode == 1, done.stdout + done.stderr
    assert f"DEMBOND_TEST_FAULT={fault}" in done.stdout and report["meta"]["test_fault"] == fault
    cases = {c["name"]: c for c in report["cases"]}
    failed = [r for r in cases[broken]["rows"] if not r["passed"]]
    assert len(failed) >= 4, f"{fault}: only {len(failed)} rows of {broken} failed"
    assert cases[intact]["passed"], f"{fault} should not affect {intact}"
    text = (tmp_path / "verify.md").read_text()
    assert "**FAIL**" in text and "## Failed rows" in text
    assert any(r["quantity"] in text for r in failed)


def test_report_without_matplotlib_has_the_tables_and_says_so(tmp_path, monkeypatch):
    from dembond.verify import report

    result = run_case(CASES["chung-ooi-3"], tmp_path / "work")
    monkeypatch.setitem(sys.modules, "matplotlib", None)   # import matplotlib now raises ImportError
    assert report.write_figures(tmp_path, [result]) is None
    report.write_markdown(tmp_path / "verify.md", {"argv": ["dembond", "verify"]}, [result], None)
    text = (tmp_path / "verify.md").read_text()
    assert "figures: not drawn (matplotlib is not installed" in text and "| alumina: restitution at e = 0.2 |" in text
    assert not (tmp_path / "figures").exists()
