"""The pieces of the ParaView files, each against an answer worked out by hand, read back with VTK's
own reader (the `vtk` wheel of the test extra): the .vtp writer, the wall surfaces, and the
fields derived per frame (fragments, damage, bond stresses of MODEL.md section 4)."""

import math

import numpy as np
import pytest

from dembond.analysis.frames import bond_stresses, damage, fragment_ids
from dembond.analysis.wall_surfaces import SURFACES, drawing_box, plane_patch, wall_surface
from dembond.io.vtk import write_collection, write_polydata

vtk_xml = pytest.importorskip("vtkmodules.vtkIOXML")
from vtkmodules.util.numpy_support import vtk_to_numpy  # noqa: E402


def read_vtp(path):
    reader = vtk_xml.vtkXMLPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    assert reader.GetErrorCode() == 0
    return reader.GetOutput()


def arrays(data):
    return {data.GetArrayName(k): vtk_to_numpy(data.GetArray(k)) for k in range(data.GetNumberOfArrays())}


# --- the .vtp writer ------------------------------------------------------------------------------

def test_polydata_lines_and_arrays_read_back_exactly(tmp_path):
    rng = np.random.default_rng(3)
    points = rng.normal(size=(5, 3))
    lines = np.array([[0, 1], [1, 2], [3, 4]])
    fields = {"speed": rng.normal(size=5), "spin": rng.normal(size=(5, 3)), "count": np.arange(5, dtype=np.int32)}
    cells = {"state": np.array([0, 1, 2], np.int8), "load": np.array([1.5, -2.0, 3.25])}
    out = read_vtp(write_polydata(tmp_path / "a.vtp", points, ("Lines", lines), fields, cells))
    assert (out.GetNumberOfPoints(), out.GetNumberOfLines(), out.GetNumberOfVerts()) == (5, 3, 0)
    np.testing.assert_array_equal(vtk_to_numpy(out.GetPoints().GetData()), points)
    np.testing.assert_array_equal(vtk_to_numpy(out.GetLines().GetConnectivityArray()), lines.ravel())
    got = arrays(out.GetPointData())
    for name, value in fields.items():
        np.testing.assert_array_equal(got[name], value)
    got = arrays(out.GetCellData())
    for name, value in cells.items():
        np.testing.assert_array_equal(got[name], value)


def test_polydata_without_points_or_cells_reads_as_empty(tmp_path):
    out = read_vtp(write_polydata(tmp_path / "e.vtp", np.zeros((0, 3)), ("Verts", np.zeros((0, 1), int)),
                                  {"time": np.zeros(0)}))
    assert out.GetNumberOfPoints() == 0 and out.GetNumberOfCells() == 0
    assert "time" in arrays(out.GetPointData())


def test_collection_lists_times_and_files(tmp_path):
    import xml.etree.ElementTree as ET

    write_collection(tmp_path / "p.pvd", [(0.0, "p/frame_000000.vtp"), (1.5e-3, "p/frame_000001.vtp")])
    sets = ET.parse(tmp_path / "p.pvd").getroot().findall("Collection/DataSet")
    assert [(float(s.get("timestep")), s.get("file")) for s in sets] == [(0.0, "p/frame_000000.vtp"),
                                                                        (1.5e-3, "p/frame_000001.vtp")]


# --- wall surfaces --------------------------------------------------------------------------------

def _edges(triangles):
    edges = {}
    for t in triangles:
        for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
            key = (min(a, b), max(a, b))
            edges[key] = edges.get(key, 0) + 1
    return edges


def _area(points, triangles):
    a, b, c = (points[triangles[:, k]] for k in range(3))
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()


def test_plane_patch_is_the_plane_cut_through_the_box():
    box = (np.zeros(3), np.array([2.0, 3.0, 4.0]))
    # z = 1 cuts the 2 x 3 rectangle; x + z = 2 cuts a 2 sqrt(2) x 3 rectangle (x from 0 to 2)
    points, triangles = plane_patch({"axis": (0, 0, -1)}, (5, 5, 1.0), box)
    assert np.allclose(points[:, 2], 1.0) and len(points) == 4
    assert _area(points, triangles) == pytest.approx(6.0)
    points, triangles = plane_patch({"axis": (1, 0, 1)}, (1.0, 0, 1.0), box)
    assert np.allclose(points[:, 0] + points[:, 2], 2.0)
    assert _area(points, triangles) == pytest.approx(2.0 * math.sqrt(2.0) * 3.0)
    # a plane beyond the box shows the box's cross-section there (same 2 x 3 rectangle at z = 10)
    points, triangles = plane_patch({"axis": (0, 0, 1)}, (0, 0, 10.0), box)
    assert np.allclose(points[:, 2], 10.0) and _area(points, triangles) == pytest.approx(6.0)


def test_plane_patch_through_a_box_corner_diagonal_is_a_hexagon():
    box = (np.zeros(3), np.ones(3))
    points, triangles = plane_patch({"axis": (1, 1, 1)}, (0.5, 0.5, 0.5), box)
    assert len(points) == 6 and len(triangles) == 4
    # regular hexagon of side sqrt(2)/2: area 3 sqrt(3)/2 s^2
    assert _area(points, triangles) == pytest.approx(1.5 * math.sqrt(3.0) * 0.5)


@pytest.mark.parametrize("wall", [{"shape": "sphere", "radius": 2.0, "axis": (0, 0, 0), "length": 0.0},
                                  {"shape": "cylinder", "radius": 1.0, "axis": (0, 1, 1), "length": 3.0}])
def test_round_walls_are_closed_meshes_of_the_right_size(wall):
    centre = np.array([1.0, -2.0, 0.5])
    points, triangles = wall_surface(wall, centre, drawing_box(np.zeros((1, 3)), np.ones(1)))
    assert set(_edges(triangles).values()) == {2}  # closed: every edge shared by two triangles
    r = points - centre
    if wall["shape"] == "sphere":
        assert np.allclose(np.linalg.norm(r, axis=1), 2.0)
        assert _area(points, triangles) == pytest.approx(4 * math.pi * 4.0, rel=0.03)  # inscribed: a bit less
    else:
        axis = np.array(wall["axis"]) / math.sqrt(2.0)
        axial = r @ axis
        radial = np.linalg.norm(r - axial[:, None] * axis, axis=1)
        assert np.allclose(np.abs(axial), 1.5)
        assert np.all(np.isclose(radial, 1.0) | np.isclose(radial, 0.0))
        assert _area(points, triangles) == pytest.approx(2 * math.pi * 3.0 + 2 * math.pi, rel=0.01)


def test_unknown_wall_shape_names_the_known_ones():
    with pytest.raises(ValueError, match="mesh"):
        wall_surface({"shape": "mesh"}, (0, 0, 0), (np.zeros(3), np.ones(3)))
    assert sorted(SURFACES) == ["cylinder", "plane", "sphere"]


# --- fields derived per frame ---------------------------------------------------------------------

def test_fragments_are_numbered_by_size_largest_first():
    # components {0, 1, 2}, {3, 4}, {5, 6}, {7}: sizes 3, 2, 2, 1; equal sizes by smallest id
    i = np.array([0, 1, 3, 6])
    j = np.array([1, 2, 4, 5])
    np.testing.assert_array_equal(fragment_ids(8, i, j), [0, 0, 0, 1, 1, 2, 2, 3])
    # without bonds every particle is its own fragment, in id order
    np.testing.assert_array_equal(fragment_ids(3, i[:0], j[:0]), [0, 1, 2])
    # the largest gets 0 wherever its ids are
    np.testing.assert_array_equal(fragment_ids(5, np.array([2, 3]), np.array([3, 4])), [1, 2, 0, 0, 0])


def test_damage_is_the_fraction_of_each_particles_bonds_gone():
    i, j = np.array([0, 0, 1]), np.array([1, 2, 2])
    intact = np.array([True, False, False])
    np.testing.assert_allclose(damage(4, i, j, intact), [0.5, 0.5, 1.0, 0.0])


def test_bond_stresses_follow_model_section_4():
    r = np.array([1.0e-3, 2.0e-3])
    area, polar = math.pi * r ** 2, 0.5 * math.pi * r ** 4
    fn = np.array([-3.0, 2.0])        # tension, then compression
    fs = np.array([[0, 4.0, 0], [0, 0, 0]])
    mn = np.array([0.0, -1.0e-3])
    mb = np.array([[0, 0, 2.0e-3], [0, 0, 0]])
    sigma, tau = bond_stresses(fn, fs, mn, mb, r)
    np.testing.assert_allclose(sigma, [3.0 / area[0] + 2 * 2.0e-3 * r[0] / polar[0], -2.0 / area[1]])
    np.testing.assert_allclose(tau, [4.0 / area[0], 1.0e-3 * r[1] / polar[1]])



def test_contacts_per_particle_counts_each_touching_pair_at_both_ends():
    from dembond.kernels.neighbors import build_half_list
    from dembond.kernels.observe import contacts_per_particle, count_contacts

    rng = np.random.default_rng(11)
    pos = rng.uniform(0.0, 1.0e-2, size=(300, 3))
    radius = rng.uniform(4.0e-4, 8.0e-4, size=300)
    row_start, nbr = build_half_list(pos, radius, 2.0e-4)
    # bonded pairs kept out of the list count too: move two listed pairs to the "bond" arrays
    d = np.linalg.norm(pos[:, None] - pos[None], axis=2)
    touching = (d < radius[:, None] + radius[None]) & ~np.eye(300, dtype=bool)
    expected = touching.sum(axis=1)
    i = np.repeat(np.arange(300), np.diff(row_start))
    listed = np.flatnonzero(touching[i, nbr])[:2]
    keep = np.ones(nbr.size, bool)
    keep[listed] = False
    rows = np.concatenate([[0], np.cumsum(np.bincount(i[keep], minlength=300))])
    count = contacts_per_particle(pos, radius, rows, nbr[keep], i[listed], nbr[listed])
    np.testing.assert_array_equal(count, expected)
    assert count.sum() == 2 * count_contacts(pos, radius, rows, nbr[keep], i[listed], nbr[listed]) > 0
