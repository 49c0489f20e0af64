"""The run-time-against-error bench (dembond/bench/accuracy.py) in its quick form."""

import csv
import importlib.util
import json
import math

import pytest

from dembond.bench.accuracy import CSV_COLUMNS, run_accuracy


@pytest.mark.slow
def test_quick_accuracy_bench_writes_its_table_and_converges_at_second_order(tmp_path):
    """run_accuracy(quick=True): a few settings per case (about 10 s once the kernels are cached).

    Files: accuracy.csv (the columns of CSV_COLUMNS, one row per setting and metric),
    accuracy.json (the same rows plus the machine and its load average), accuracy.md, and
    accuracy.png when matplotlib is installed. Every successful row has a finite, non-negative
    error and a positive stepping time; the setting past the stability limit (3 T_R for the
    impact) is an 'unstable' row without an error, not an exception; every (case, metric) with
    errors has a Pareto point.

    Physics, on the two-sphere Hertz impact (glass, 20 m/s, t_c = 4.034e-5 s), contact time
    against Hertz theory at dt = 0.05, 0.1 and 0.2 T_R (93, 47 and 24 steps over the run): velocity
    Verlet is second order and the contact time is measured exactly from the free flight before
    and after, so its error must fall strictly as dt falls, with an observed order
    log(err(0.2) / err(0.05)) / log(4) of 2 within 0.3 (measured 2.03: errors 2.2e-3, 5.4e-4,
    1.3e-4), and stay below 3e-4 at 0.05 T_R (measured 1.3e-4). A first-order integrator (order
    1), a missing factor in E*, R* or m* (errors of 13-24 %) or a contact time constant other than
    2.868 (Johnson 1985) would fail this.
    """
    rows = run_accuracy(tmp_path, quick=True, echo=lambda *args: None)
    for name in ("accuracy.csv", "accuracy.json", "accuracy.md"):
        assert (tmp_path / name).is_file(), name
    if importlib.util.find_spec("matplotlib") is not None:
        assert (tmp_path / "accuracy.png").stat().st_size > 0

    with open(tmp_path / "accuracy.csv", newline="") as handle:
        table = list(csv.DictReader(handle))
    assert list(table[0]) == CSV_COLUMNS and len(table) == len(rows)
    data = json.loads((tmp_path / "accuracy.json").read_text())
    assert len(data["rows"]) == len(rows)
    assert len(data["meta"]["load_average"]["start"]) == 3 and data["meta"]["machine"]["cpu_count"]

    assert {r["status"] for r in rows} <= {"ok", "unstable", "reference"}
    ok = [r for r in rows if r["status"] == "ok"]
    assert {r["case"] for r in ok} == {"hertz_impact", "hertz_impact_damped", "cantilever", "compression"}
    for r in ok:
        assert math.isfinite(r["error"]) and r["error"] >= 0.0, r
        assert r["wall_time_s"] > 0.0 and r["steps"] > 0, r
    unstable = [r for r in rows if r["status"] == "unstable"]
    assert any(r["case"] == "hertz_impact" and r["value"] == 3.0 for r in unstable)
    assert all(r["error"] is None for r in unstable)
    for key in {(r["case"], r["metric"]) for r in ok}:
        assert any(r["pareto"] for r in ok if (r["case"], r["metric"]) == key), key

    hertz = sorted((r for r in ok if r["case"] == "hertz_impact" and r["metric"] == "contact_time"),
                   key=lambda r: r["dt"])
    assert [r["value"] for r in hertz] == [0.05, 0.1, 0.2]
    errors = [r["error"] for r in hertz]
    assert errors[0] < errors[1] < errors[2], errors
    order = math.log(errors[2] / errors[0]) / math.log(hertz[2]["dt"] / hertz[0]["dt"])
    assert abs(order - 2.0) < 0.3, f"observed order {order:.2f} (errors {errors})"
    assert errors[0] < 3e-4, errors
