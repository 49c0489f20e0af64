"""dembond.analysis.summary on a run directory written by hand."""

import csv
import json

import pytest

from dembond.analysis import SummaryError, format_summary_table, summarize_run, write_summary

RUN_INFO = {
    "status": "finished", "steps": 2000, "time": 2.0e-3, "dt": 1.0e-6, "dt_source": "rayleigh",
    "rayleigh_time": 5.0e-6, "bond_limit": None, "n_particles": 100, "n_walls": 2,
    "wall_time_s": 12.5, "stepping_time_s": 10.0, "compile_time_s": 2.0, "setup_time_s": 0.5,
    "threads": 2,
}
RESOLVED = """\
name: ucs-test
seed: 7
walls:
  - {name: bottom, material: steel, plane: {point: [0, 0, 0], normal: [0, 0, 1]}}
  - {name: top, material: steel, plane: {point: [0, 0, 4.0e-3], normal: [0, 0, -1]}}
"""
WALL_COLUMNS = [f"{w}_{c}" for w in ("bottom", "top") for c in ("x", "y", "z", "fx", "fy", "fz")]
HEADER = ["time", "step", "bonds_intact", "broken_tensile", "broken_shear", "lost",
          "kinetic_energy", "coordination", *WALL_COLUMNS, "future_column"]
ROWS = [
    # time, step, intact, tensile, shear, lost, ke, coordination, bottom x..fz, top x..fz, extra
    [0.0, 0, 10, 0, 0, 0, 0.0, 6.0, 0, 0, 0, 0, 0, 0, 0, 0, 4e-3, 0, 0, 0, 9],
    [1e-3, 1000, 8, 1, 1, 0, 2.0, 5.0, 0, 0, 0, 3.0, 0, 4.0, 0, 0, 3.9e-3, 0, 0, -12.0, 9],
    [2e-3, 2000, 5, 3, 1, 1, 1.0, 4.0, 0, 0, 0, 1.0, -7.0, 1.0, 0, 0, 3.8e-3, 0, 0, -6.0, 9],
]


def _write_run(run_dir):
    run_dir.mkdir(exist_ok=True)
    (run_dir / "run_info.json").write_text(json.dumps(RUN_INFO))
    (run_dir / "resolved.yaml").write_text(RESOLVED)
    (run_dir / "provenance.json").write_text(
        json.dumps({"dembond_version": "0.1.0", "git_commit": "abc123", "seed": 7}))
    lines = [",".join(HEADER)] + [",".join(repr(v) for v in row) for row in ROWS]
    (run_dir / "timeseries.csv").write_text("\n".join(lines) + "\n")
    return run_dir


def test_summary_values_from_known_rows(tmp_path):
    s = summarize_run(_write_run(tmp_path / "run"))
    assert s["name"] == "ucs-test" and s["status"] == "finished" and s["seed"] == 7
    assert s["steps"] == 2000 and s["simulated_time"] == 2.0e-3 and s["dt_source"] == "rayleigh"
    assert s["particle_steps_per_s"] == pytest.approx(100 * 2000 / 10.0)
    assert s["particles"] == 100
    assert s["mean_coordination"] == pytest.approx(5.0)
    assert s["final_coordination"] == 4.0
    assert s["kinetic_energy_final"] == 1.0 and s["kinetic_energy_max"] == 2.0
    assert s["walls"]["bottom"] == {
        # the peak of |F| (last row, sqrt(1 + 49 + 1)), not of the components (row 2 has |F| = 5)
        "peak_force": pytest.approx(51 ** 0.5), "peak_fx": 3.0, "peak_fy": 7.0, "peak_fz": 4.0,
        "final_position": [0.0, 0.0, 0.0]}
    assert s["walls"]["top"]["peak_force"] == 12.0
    assert s["walls"]["top"]["final_position"] == [0.0, 0.0, 3.8e-3]
    counts = ("intact_final", "broken_tensile", "broken_shear", "lost")
    assert all(type(s["bonds"][k]) is int for k in counts)
    assert s["bonds"] == {"intact_final": 5, "broken_tensile": 3, "broken_shear": 1, "lost": 1,
                          "formed": None, "first_break_time": None}
    assert s["code_version"] == "0.1.0" and s["git_commit"] == "abc123"


def test_write_summary_json_csv_and_table(tmp_path):
    run_dir = _write_run(tmp_path / "run")
    s = summarize_run(run_dir)
    write_summary(run_dir, s)
    assert json.loads((run_dir / "summary.json").read_text()) == s
    with open(run_dir / "summary.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["key", "value"]
    table = dict(rows[1:])
    assert float(table["walls.top.peak_force"]) == 12.0
    assert table["bonds.broken_tensile"] == "3"
    assert json.loads(table["walls.top.final_position"]) == [0.0, 0.0, 3.8e-3]
    text = format_summary_table(s)
    assert "walls.top.peak_force" in text and "12" in text
    assert len({line.index(line.split()[1]) for line in text.splitlines()}) == 1  # aligned


def test_missing_optional_files_give_nulls(tmp_path):
    run_dir = _write_run(tmp_path / "run")
    (run_dir / "resolved.yaml").unlink()
    (run_dir / "provenance.json").unlink()
    s = summarize_run(run_dir)
    assert s["name"] is None and s["seed"] is None and s["git_commit"] is None
    assert s["walls"] == {}
    assert s["bonds"]["intact_final"] == 5


def test_zero_stepping_time_and_no_rows(tmp_path):
    run_dir = _write_run(tmp_path / "run")
    (run_dir / "run_info.json").write_text(json.dumps({**RUN_INFO, "stepping_time_s": 0.0}))
    (run_dir / "timeseries.csv").write_text(",".join(HEADER) + "\n")
    s = summarize_run(run_dir)
    assert s["particle_steps_per_s"] is None
    assert s["mean_coordination"] is None and s["kinetic_energy_max"] is None
    assert s["walls"]["top"]["peak_force"] is None


def test_not_a_run_directory(tmp_path):
    with pytest.raises(SummaryError, match=r"is not a dembond run directory \(no run_info.json\)"):
        summarize_run(tmp_path)
    (tmp_path / "run_info.json").write_text("{}")
    with pytest.raises(SummaryError, match="no timeseries.csv"):
        summarize_run(tmp_path)


def test_summary_table_prints_si_units(tmp_path):
    from dembond.analysis.summary import unit_of

    text = format_summary_table(summarize_run(_write_run(tmp_path / "run")))
    rows = {line.split()[0]: line for line in text.splitlines()}
    assert rows["walls.top.peak_force"].endswith("[N]")
    assert rows["walls.top.final_position"].endswith("[m]")
    assert rows["simulated_time"].endswith("[s]") and rows["dt"].endswith("[s]")
    assert rows["kinetic_energy_final"].endswith("[J]")
    assert rows["mean_coordination"].endswith("[-]")
    assert not rows["bonds.broken_tensile"].endswith("]")  # a count
    assert [unit_of(k) for k in ("protocol.peak_stress", "protocol.strain_at_peak", "protocol.time_at_peak",
                                 "energy.balance_drift_relative", "particle_steps_per_s", "protocol.frequency",
                                 "protocol.worn_volume", "bonds.first_break_time", "seed")] == \
        ["Pa", "-", "s", "-", "1/s", "Hz", "m^3", "s", ""]
