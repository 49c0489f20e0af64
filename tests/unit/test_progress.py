"""The progress line: share of simulated time done (percentage and bar), ETA with the stop-rule note,
and the physics at a glance (kinetic energy, broken fraction, largest wall force)."""

import io

from dembond.engine.progress import Progress


def _line(tmp_path, step, status, stop_rules=False):
    progress = Progress(tmp_path / "run.log", end_step=1000, dt=1.0e-6, stream=io.StringIO(), stop_rules=stop_rules)
    return progress._line(step, status, rate=100.0)


def test_line_shows_share_of_simulated_time_and_the_physics(tmp_path):
    line = _line(tmp_path, 250, dict(kinetic=1.5e-3, broken=30, formed=240, wall_force=12.5))
    assert "[#####---------------]  25.0 %" in line
    assert "t = 0.00025 of 0.001 s" in line and "step 250/1000" in line and "ETA 00:07" in line
    assert "KE 0.0015 J" in line and "broken 12.5%" in line and "max wall force 12.5 N" in line
    assert "stop rules" not in line


def test_line_says_stop_rules_may_end_it_sooner(tmp_path):
    line = _line(tmp_path, 1000, dict(kinetic=None, broken=0, formed=0, wall_force=None), stop_rules=True)
    assert "[####################] 100.0 %" in line and "(stop rules may end it sooner)" in line
    assert "KE" not in line and "broken" not in line and "wall force" not in line


def test_a_log_that_cannot_be_written_never_stops_the_run(tmp_path):
    stream = io.StringIO()
    progress = Progress(tmp_path / "run.log", end_step=10, dt=1.0, stream=stream)

    class FullDisk(io.StringIO):
        def write(self, text):
            raise OSError(28, "No space left on device")

    progress.log = FullDisk()
    progress.message("still shown")
    progress.message("and again")
    progress.close()
    assert stream.getvalue() == "still shown\nand again\n"
