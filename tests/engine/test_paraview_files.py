"""The ParaView files of a real run, read with VTK's reader (and ParaView's own where installed).

Scene: a chain of four spheres (R = 1 mm, touching, three bonds), 0-1 clamped, 2-3 pulled along the
chain at v = 1 mm/s. Only the middle bond 1-2 stretches; its tensile stress grows as S_n v t and
reaches sigma_max = 10 MPa at t = sigma_max / (S_n v) = 1.0 ms (the bonded-pair case of
configs/bonded_pair_tension.yaml), so the frames before 1 ms show three bond lines and no crack,
the frames after show two lines, one tensile crack point between particles 1 and 2, and two
fragments of two particles each. Three walls clear of the chain (a plane, a sphere rising at 1 m/s,
a cylinder) are drawn in every frame.
"""

import json
import shutil
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from dembond.cli import main

from dembond.io.events import read_events

vtk_xml = pytest.importorskip("vtkmodules.vtkIOXML")
from vtkmodules.util.numpy_support import vtk_to_numpy  # noqa: E402

S_N, V, SIGMA_MAX = 1.0e13, 1.0e-3, 1.0e7
BREAK_TIME = SIGMA_MAX / (S_N * V)
SPHERE_START, SPHERE_SPEED = np.array([3.0e-3, 0.0, 6.0e-3]), 1.0


def _deck(tmp_path, name, paraview=True):
    text = textwrap.dedent(f"""\
        name: {name}
        materials:
          rock: {{density: 2650.0, youngs_modulus: 5.0e9, poisson_ratio: 0.25}}
        interactions:
          - {{materials: [rock, rock], restitution: 0.5, friction: 0.5}}
        particles:
          - material: rock
            list:
              - {{position: [0, 0, 0], radius: 1.0e-3}}
              - {{position: [2.0e-3, 0, 0], radius: 1.0e-3}}
              - {{position: [4.0e-3, 0, 0], radius: 1.0e-3}}
              - {{position: [6.0e-3, 0, 0], radius: 1.0e-3}}
        bonds:
          normal_stiffness: {S_N}
          shear_stiffness: 4.0e12
          normal_strength: {SIGMA_MAX}
          shear_strength: {SIGMA_MAX}
        walls:
          - {{name: floor, material: rock, plane: {{point: [0, 0, -2.0e-3], normal: [0, 0, 1]}}}}
          - name: ball
            material: rock
            sphere: {{center: {SPHERE_START.tolist()}, radius: 1.0e-3}}
            motion: {{velocity: [0, 0, {SPHERE_SPEED}]}}
          - {{name: rod, material: rock, cylinder: {{center: [3.0e-3, 0, -5.0e-3], axis: [0, 1, 0], radius: 1.0e-3,
              length: 4.0e-3}}}}
        groups:
          - {{name: anchor, ids: [0, 1], motion: fixed}}
          - {{name: puller, ids: [2, 3], motion: {{velocity: [{V}, 0, 0]}}}}
        time: {{end: 1.5e-3}}
        output:
          dir: {tmp_path / name}
          sample_every: 1.0e-5
          frames_every: 1.0e-4
          checkpoint_every: 5.0e-4
          paraview: {str(paraview).lower()}
        """)
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


def _dembond(*args):
    return subprocess.run([sys.executable, "-m", "dembond.cli", *map(str, args)], capture_output=True, text=True)


def _export(*args):
    return CliRunner().invoke(main, ["export", *map(str, args)])


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("chain")
    result = _dembond("run", _deck(tmp, "chain"), "-q")
    assert result.returncode == 0, result.stderr
    return tmp / "chain"


def read_vtp(path):
    reader = vtk_xml.vtkXMLPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    assert reader.GetErrorCode() == 0, path
    return reader.GetOutput()


def fields(data):
    return {data.GetArrayName(k): vtk_to_numpy(data.GetArray(k)) for k in range(data.GetNumberOfArrays())}


def collection(path):
    return [(float(s.get("timestep")), path.parent / s.get("file"))
            for s in ET.parse(path).getroot().findall("Collection/DataSet")]


def test_every_frame_has_its_files_and_counts_equal_the_runs_records(run):
    with h5py.File(run / "results.h5", "r") as f:
        steps, times = f["particles/all/position/step"][()], f["particles/all/position/time"][()]
        intact_steps = f["observables/bonds_intact/step"][()]
        intact = f["observables/bonds_intact/value"][()]
        force = f["particles/all/force/value"][()]
    events = read_events(run / "bonds_broken.csv")
    assert len(steps) == 16 and list(events["mode"]) == ["tensile"]
    pvd = {kind: collection(run / "paraview" / f"{kind}.pvd") for kind in ("particles", "bonds", "cracks", "walls")}
    for kind, entries in pvd.items():
        assert [t for t, _ in entries] == list(times), kind
    for k, step in enumerate(steps):
        particles = read_vtp(pvd["particles"][k][1])
        bonds = read_vtp(pvd["bonds"][k][1])
        cracks = read_vtp(pvd["cracks"][k][1])
        assert particles.GetNumberOfPoints() == particles.GetNumberOfVerts() == 4
        assert bonds.GetNumberOfLines() == intact[np.searchsorted(intact_steps, step)]
        assert cracks.GetNumberOfPoints() == np.count_nonzero(events["step"] <= step)
        np.testing.assert_array_equal(fields(particles.GetPointData())["force"], force[k])


def test_pulled_bond_is_a_line_before_and_a_crack_point_after(run):
    entries = {kind: collection(run / "paraview" / f"{kind}.pvd") for kind in ("particles", "bonds", "cracks")}
    times = [t for t, _ in entries["bonds"]]
    before = max(k for k, t in enumerate(times) if t < BREAK_TIME)
    after = min(k for k, t in enumerate(times) if t > BREAK_TIME)
    event = read_events(run / "bonds_broken.csv")

    bonds = read_vtp(entries["bonds"][before][1])
    lines = vtk_to_numpy(bonds.GetLines().GetConnectivityArray()).reshape(-1, 2)
    np.testing.assert_array_equal(lines, [[0, 1], [1, 2], [2, 3]])
    cell = fields(bonds.GetCellData())
    # the middle bond carries sigma = S_n v t (within one step's increment), the clamped ones nothing
    t = times[before]
    assert cell["normal_stress"][1] == pytest.approx(S_N * V * t, rel=2e-3)
    assert cell["utilisation"][1] == pytest.approx(S_N * V * t / SIGMA_MAX, rel=2e-3)
    assert cell["normal_force"][1] < 0.0 and np.allclose(cell["normal_stress"][[0, 2]], 0.0, atol=1e-6)
    assert cell["length"][1] == pytest.approx(2.0e-3 + V * t, rel=1e-6)
    assert read_vtp(entries["cracks"][before][1]).GetNumberOfPoints() == 0

    bonds = read_vtp(entries["bonds"][after][1])
    lines = vtk_to_numpy(bonds.GetLines().GetConnectivityArray()).reshape(-1, 2)
    np.testing.assert_array_equal(lines, [[0, 1], [2, 3]])
    cracks = read_vtp(entries["cracks"][after][1])
    point = vtk_to_numpy(cracks.GetPoints().GetData())
    np.testing.assert_allclose(point, [[event["x"][0], event["y"][0], event["z"][0]]])
    assert 3.0e-3 < point[0, 0] < 3.0e-3 + V * BREAK_TIME  # between particles 1 and 2
    crack = fields(cracks.GetPointData())
    assert crack["mode"][0] == 1 and crack["sigma"][0] >= SIGMA_MAX and crack["bond"][0] == 1

    first = fields(read_vtp(entries["particles"][0][1]).GetPointData())
    last = fields(read_vtp(entries["particles"][-1][1]).GetPointData())
    np.testing.assert_array_equal(first["fragment"], [0, 0, 0, 0])
    np.testing.assert_array_equal(last["fragment"], [0, 0, 1, 1])  # two fragments of two
    np.testing.assert_allclose(last["damage"], [0.0, 0.5, 0.5, 0.0])
    np.testing.assert_array_equal(last["bonds"], [1, 1, 1, 1])
    np.testing.assert_array_equal(last["group"], [0, 0, 1, 1])
    moved = V * entries["particles"][-1][0]
    np.testing.assert_allclose(last["displacement"][:, 0], [0.0, 0.0, moved, moved], rtol=1e-9, atol=1e-15)


def test_walls_are_drawn_where_they_are(run):
    for t, path in collection(run / "paraview" / "walls.pvd")[::5]:
        walls = read_vtp(path)
        points = vtk_to_numpy(walls.GetPoints().GetData())
        owner = fields(walls.GetCellData())["wall"]
        cells = vtk_to_numpy(walls.GetPolys().GetConnectivityArray()).reshape(-1, 3)
        assert set(owner) == {0, 1, 2}
        floor = points[np.unique(cells[owner == 0])]
        assert np.allclose(floor[:, 2], -2.0e-3)
        # the patch spans the chain (x from -1 to 7 mm) plus the margin
        assert floor[:, 0].min() < -1.0e-3 and floor[:, 0].max() > 7.0e-3
        ball = points[np.unique(cells[owner == 1])]
        np.testing.assert_allclose(ball.mean(axis=0), SPHERE_START + [0, 0, SPHERE_SPEED * t], atol=1e-9)


def test_export_writes_the_runs_files_again_and_subsets(run, tmp_path):
    quiet = _dembond("run", _deck(tmp_path, "chain", paraview=False), "-q")
    assert quiet.returncode == 0, quiet.stderr
    assert not (tmp_path / "chain" / "paraview").exists()
    result = _export(tmp_path / "chain")
    assert result.exit_code == 0, result.output
    ours, theirs = run / "paraview", tmp_path / "chain" / "paraview"
    mine = sorted(p.relative_to(ours) for p in ours.rglob("*.*"))
    assert mine == sorted(p.relative_to(theirs) for p in theirs.rglob("*.*")) and len(mine) == 4 + 4 * 16
    for name in mine:
        assert (ours / name).read_bytes() == (theirs / name).read_bytes(), name

    result = _export(run, "--frames", "2:12:5", "-o", tmp_path / "some")
    assert result.exit_code == 0, result.output
    assert [p.name for _, p in collection(tmp_path / "some" / "bonds.pvd")] == ["frame_000002.vtp",
                                                                              "frame_000007.vtp"]
    for bad in ("a:b", "1:2:0", "1:2:3:4"):
        result = _export(run, "--frames", bad)
        assert result.exit_code == 2 and "--frames" in result.output
    result = _export(tmp_path)
    assert result.exit_code == 2 and "results.h5" in result.output and "Traceback" not in result.output


PVPYTHON_SCRIPT = """
import json, sys
from paraview.simple import OpenDataFile
out = {}
for path in sys.argv[1:]:
    source = OpenDataFile(path)
    source.UpdatePipeline(source.TimestepValues[-1])
    info = source.GetDataInformation()
    out[path] = dict(reader=type(source).__name__, times=len(source.TimestepValues),
                     points=info.GetNumberOfPoints(), cells=info.GetNumberOfCells(),
                     arrays=sorted(a.Name for a in source.PointData) + sorted(a.Name for a in source.CellData))
print(json.dumps(out))
"""


@pytest.mark.skipif(shutil.which("pvpython") is None, reason="ParaView's pvpython is not installed")
def test_paraviews_default_readers_open_the_run(run, tmp_path):
    script = tmp_path / "open.py"
    script.write_text(PVPYTHON_SCRIPT)
    paths = [str(run / "paraview" / f"{kind}.pvd") for kind in ("particles", "bonds", "cracks", "walls")]
    paths.append(str(run / "results.xdmf"))
    result = subprocess.run(["pvpython", "--force-offscreen-rendering", str(script), *paths], capture_output=True,
                            text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    opened = json.loads(result.stdout.strip().splitlines()[-1])
    particles, bonds, cracks, walls, xdmf = (opened[p] for p in paths)
    assert particles["reader"] == "PVDReader" and particles["times"] == 16
    assert particles["points"] == 4 and {"radius", "damage", "fragment", "velocity"} <= set(particles["arrays"])
    assert bonds["cells"] == 2 and {"normal_stress", "utilisation"} <= set(bonds["arrays"])
    assert cracks["points"] == 1 and walls["cells"] > 0 and "force" in walls["arrays"]
    assert xdmf["reader"] == "Xdmf3ReaderS" and xdmf["times"] == 16 and xdmf["points"] == xdmf["cells"] == 4
    assert {"radius", "velocity"} <= set(xdmf["arrays"])


def test_summarize_plots_draws_the_specimen(run):
    pytest.importorskip("matplotlib")
    from dembond.analysis.specimen import section_axes

    result = CliRunner().invoke(main, ["summarize", str(run), "--plots"])
    assert result.exit_code == 0, result.output
    assert (run / "specimen.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and "specimen.png" in result.output
    assert "bonds_broken.png" in result.output
    # the chain lies along x at y = 0: the x-z section through y = 0
    with h5py.File(run / "results.h5", "r") as f:
        assert section_axes(f["particles/all/position/value"][0], f["particles/all/radius"][()]) == (1, 0, 2, 0.0)


NEWER_DATASETS = ("particles/all/force", "particles/all/torque", "particles/all/contacts", "particles/all/material",
                  "particles/all/group", "bonds/normal_force", "bonds/shear_force", "bonds/twisting_moment",
                  "bonds/bending_moment", "bonds/radius", "bonds/normal_strength", "bonds/shear_strength", "walls")


def test_export_of_a_run_recorded_before_loads_and_walls(run, tmp_path):
    old = tmp_path / "old"
    old.mkdir()
    for name in ("results.h5", "resolved.yaml", "bonds_broken.csv"):
        shutil.copy(run / name, old / name)
    with h5py.File(old / "results.h5", "a") as f:
        for name in NEWER_DATASETS:
            del f[name]
    result = _export(old)
    assert result.exit_code == 0, result.output
    last = collection(old / "paraview" / "particles.pvd")[-1][1]
    got = fields(read_vtp(last).GetPointData())
    assert {"velocity", "displacement", "damage", "fragment"} <= set(got) and "force" not in got
    np.testing.assert_array_equal(got["fragment"], [0, 0, 1, 1])
    bonds = fields(read_vtp(collection(old / "paraview" / "bonds.pvd")[-1][1]).GetCellData())
    assert bonds["length"].size == 2 and "normal_stress" not in bonds
    # the walls come from resolved.yaml, placed and loaded from the time series at the frame's step
    t, path = collection(old / "paraview" / "walls.pvd")[-1]
    walls = read_vtp(path)
    points = vtk_to_numpy(walls.GetPoints().GetData())
    owner = fields(walls.GetCellData())["wall"]
    cells = vtk_to_numpy(walls.GetPolys().GetConnectivityArray()).reshape(-1, 3)
    ball = points[np.unique(cells[owner == 1])]
    np.testing.assert_allclose(ball.mean(axis=0), SPHERE_START + [0, 0, SPHERE_SPEED * t], atol=1e-9)
    assert "force" in fields(walls.GetCellData())
