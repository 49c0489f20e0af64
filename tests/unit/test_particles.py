"""Particle generation from decks (lattices, lists, files) and group selection."""

import re
import textwrap

import h5py
import numpy as np
import pytest

from dembond.deck import DeckError, load_deck
from dembond.engine.particles import build_particles, select_group

HEADER = """\
materials:
  oxide: {density: 5240.0, youngs_modulus: 1.0e11, poisson_ratio: 0.25}
  steel: {density: 7850.0, youngs_modulus: 2.1e11, poisson_ratio: 0.3}
interactions:
  - {materials: [oxide, oxide], restitution: 0.5, friction: 0.5}
  - {materials: [steel, steel], restitution: 0.5, friction: 0.5}
  - {materials: [oxide, steel], restitution: 0.5, friction: 0.5}
time: {end: 1.0}
"""


def deck_with(tmp_path, body):
    """A deck of HEADER (8 lines) followed by `body`."""
    path = tmp_path / "deck.yaml"
    path.write_text(HEADER + textwrap.dedent(body))
    return load_deck(path)


def lattice_deck(tmp_path, kind, box_max, radius=0.5, spacing=None, region=None):
    region = region or f"{{box: {{min: [0, 0, 0], max: {list(box_max)}}}}}"
    extra = f", spacing: {spacing}" if spacing else ""
    return deck_with(tmp_path, f"""\
        particles:
          - material: oxide
            lattice: {{kind: {kind}, region: {region}, radius: {radius}{extra}}}
        """)


def pair_distances(position):
    return np.linalg.norm(position[:, None, :] - position[None, :, :], axis=-1)


def nearest_neighbour_distance(position):
    d = pair_distances(position)
    np.fill_diagonal(d, np.inf)
    return d.min()


def neighbours_of_most_central(position, distance):
    centre = position.mean(axis=0)
    site = np.argmin(np.linalg.norm(position - centre, axis=1))
    d = np.linalg.norm(position - position[site], axis=1)
    return int(np.sum(np.isclose(d, distance, rtol=1e-9)))


def test_sc_box_that_fits_three_per_side_gets_27(tmp_path):
    particles = build_particles(lattice_deck(tmp_path, "sc", [3.0, 3.0, 3.0]))
    assert len(particles) == 27
    assert nearest_neighbour_distance(particles.position) == pytest.approx(1.0)
    assert particles.position.min(axis=0) == pytest.approx([0.5, 0.5, 0.5])
    assert particles.position.max(axis=0) == pytest.approx([2.5, 2.5, 2.5])


def test_sc_spacing_sets_the_distance(tmp_path):
    particles = build_particles(lattice_deck(tmp_path, "sc", [4.0, 1.0, 1.0], spacing=1.5))
    assert len(particles) == 3  # centres at 0.5, 2.0, 3.5
    assert nearest_neighbour_distance(particles.position) == pytest.approx(1.5)


@pytest.mark.parametrize("kind", ["fcc", "hcp"])
def test_close_packed_lattices_have_12_neighbours_at_spacing(tmp_path, kind):
    particles = build_particles(lattice_deck(tmp_path, kind, [5.0, 5.0, 5.0], radius=0.4, spacing=1.0))
    assert nearest_neighbour_distance(particles.position) == pytest.approx(1.0)
    assert neighbours_of_most_central(particles.position, 1.0) == 12
    assert np.all(particles.position - 0.4 >= -1e-12) and np.all(particles.position + 0.4 <= 5.0 + 1e-12)


def test_lattice_order_is_x_fastest_then_y_then_z(tmp_path):
    position = build_particles(lattice_deck(tmp_path, "sc", [2.0, 3.0, 2.0])).position
    order = np.lexsort((position[:, 0], position[:, 1], position[:, 2]))
    assert np.array_equal(order, np.arange(len(position)))
    assert position[1] == pytest.approx([1.5, 0.5, 0.5])


def test_cylinder_region_keeps_whole_spheres_inside(tmp_path):
    region = "{cylinder: {base: [0, 0, 0], axis: [0, 0, 1], radius: 2.0, height: 3.0}}"
    position = build_particles(lattice_deck(tmp_path, "sc", None, region=region)).position
    radial = np.linalg.norm(position[:, :2], axis=1)
    assert len(position) > 0 and np.all(radial <= 1.5 + 1e-12)
    assert np.all((position[:, 2] >= 0.5 - 1e-12) & (position[:, 2] <= 2.5 + 1e-12))


def test_sphere_region_keeps_whole_spheres_inside(tmp_path):
    region = "{sphere: {center: [1.0, 2.0, 3.0], radius: 2.5}}"
    position = build_particles(lattice_deck(tmp_path, "sc", None, region=region)).position
    dist = np.linalg.norm(position - np.array([1.0, 2.0, 3.0]), axis=1)
    assert np.all(dist <= 2.0 + 1e-9)
    # sc sites from the bounding box's corner + radius: (-1, 0, 1) + integers; those within 2 of the centre
    grid = np.stack(np.meshgrid(*(np.arange(-1.0, 3.5) + o for o in (0.0, 1.0, 2.0)), indexing="ij"), -1)
    expected = grid.reshape(-1, 3)
    expected = expected[np.linalg.norm(expected - np.array([1.0, 2.0, 3.0]), axis=1) <= 2.0]
    assert len(position) == len(expected) > 0


def test_group_selection_in_a_sphere_region(tmp_path):
    deck = deck_with(tmp_path, """\
        particles:
          - material: oxide
            lattice: {kind: sc, region: {box: {min: [0, 0, 0], max: [5, 5, 5]}}, radius: 0.5}
        groups:
          - {name: core, region: {sphere: {center: [2.5, 2.5, 2.5], radius: 1.01}}, motion: fixed}
        """)
    p = build_particles(deck)
    core = select_group(deck.groups[0], p.position, p.radius)
    # the centre site and its six neighbours at distance 1
    assert len(core) == 7
    assert np.allclose(np.linalg.norm(p.position[core] - 2.5, axis=1).max(), 1.0)


def test_ids_follow_sources_then_items_and_carry_materials_and_loads(tmp_path):
    deck = deck_with(tmp_path, """\
        particles:
          - material: steel
            list:
              - {position: [10, 0, 0], radius: 0.5, velocity: [1, 2, 3], force: [0, 0, -1]}
              - {position: [20, 0, 0], radius: 0.25, angular_velocity: [0, 0, 5], torque: [1, 0, 0]}
          - material: oxide
            lattice: {kind: sc, region: {box: {min: [0, 0, 0], max: [2, 1, 1]}}, radius: 0.5}
        """)
    p = build_particles(deck)
    assert len(p) == 4
    assert p.position[:, 0] == pytest.approx([10, 20, 0.5, 1.5])
    assert p.radius == pytest.approx([0.5, 0.25, 0.5, 0.5])
    assert p.material.tolist() == [1, 1, 0, 0] and p.material.dtype == np.int32
    assert p.velocity[0] == pytest.approx([1, 2, 3]) and p.angular_velocity[1] == pytest.approx([0, 0, 5])
    assert p.force[0] == pytest.approx([0, 0, -1]) and p.torque[1] == pytest.approx([1, 0, 0])
    assert not p.velocity[2:].any()


def test_csv_file_relative_to_deck(tmp_path):
    (tmp_path / "specimen.csv").write_text("radius,x,y,z,vx,vy,vz\n0.5,1,2,3,4,5,6\n0.25,7,8,9,0,0,0\n")
    deck = deck_with(tmp_path, """\
        particles:
          - {material: oxide, file: specimen.csv}
        """)
    p = build_particles(deck)
    assert p.position == pytest.approx(np.array([[1, 2, 3], [7, 8, 9]]))
    assert p.radius == pytest.approx([0.5, 0.25])
    assert p.velocity[0] == pytest.approx([4, 5, 6]) and not p.angular_velocity.any()


def test_h5_file_uses_last_frame(tmp_path):
    with h5py.File(tmp_path / "specimen.h5", "w") as f:
        f["particles/all/position/value"] = np.array([np.zeros((2, 3)), [[1, 2, 3], [4, 5, 6]]])
        f["particles/all/radius"] = [0.5, 0.5]
        f["particles/all/velocity"] = [[1, 0, 0], [0, 1, 0]]
    deck = deck_with(tmp_path, """\
        particles:
          - {material: oxide, file: specimen.h5}
        """)
    p = build_particles(deck)
    assert p.position == pytest.approx(np.array([[1, 2, 3], [4, 5, 6]]))
    assert p.velocity[1] == pytest.approx([0, 1, 0])


@pytest.mark.parametrize("content, message", [
    (None, "file not found"),
    ("x,y,radius\n1,2,3\n", "columns must be x,y,z,radius"),
    ("x,y,z,radius\n1,2,3,abc\n", "not a number"),
    ("x,y,z,radius\n1,2,3,-1\n", "radii > 0"),
    ("x,y,z,radius\n", "holds no particles"),
    ("", "empty file"),
    ("x,y,z,radius\n1,2,3,0.1\n1,2,3\n", "specimen.csv:3: 3 values for 4 columns"),
    ("x,y,z,radius\n1,2,3,inf\n", "specimen.csv:2: radius [inf] is not finite"),
    ("x,y,z,radius,vx,vy,vz\n0,0,0,1,0,0,0\n5,0,0,1,nan,0,0\n",
     "specimen.csv:3: velocity [nan, 0.0, 0.0] is not finite"),
    ("x,y,z,radius\n0,0,0,1\n0,0,-inf,1\n", "specimen.csv:3: position"),
])
def test_bad_file_is_a_deck_error_at_the_source(tmp_path, content, message):
    if content is not None:
        (tmp_path / "specimen.csv").write_text(content)
    deck = deck_with(tmp_path, """\
        particles:
          - {material: oxide, file: specimen.csv}
        """)
    with pytest.raises(DeckError, match=rf"deck\.yaml:10:\d+: particles\[0\]\.file: .*{re.escape(message)}"):
        build_particles(deck)


def test_region_too_small_for_one_sphere(tmp_path):
    with pytest.raises(DeckError, match=r"deck\.yaml:11:\d+: particles\[0\]\.lattice: makes no particles"):
        build_particles(lattice_deck(tmp_path, "sc", [0.5, 0.5, 0.5]))


GROUPS = """\
    particles:
      - material: oxide
        lattice: {kind: sc, region: {box: {min: [0, 0, 0], max: [3, 1, 1]}}, radius: 0.5}
    groups:
      - name: left
        region: {box: {min: [-1, -1, -1], max: [1.0, 2, 2]}}
        motion: fixed
      - name: tip
        ids: [2, 0]
        load: {force: [0, 0, -1]}
      - name: bad
        ids: [1, 3]
        motion: {velocity: [1, 0, 0]}
      - name: nobody
        region: {cylinder: {base: [10, 0, 0], axis: [1, 0, 0], radius: 1, height: 1}}
        motion: fixed
    """


def test_group_selection_by_region_and_ids(tmp_path):
    deck = deck_with(tmp_path, GROUPS)
    p = build_particles(deck)
    assert select_group(deck.groups[0], p.position, p.radius).tolist() == [0]
    tip = select_group(deck.groups[1], p.position, p.radius)
    assert tip.tolist() == [2, 0] and tip.dtype == np.int64


def test_group_id_out_of_range(tmp_path):
    deck = deck_with(tmp_path, GROUPS)
    p = build_particles(deck)
    with pytest.raises(DeckError, match=r"deck\.yaml:20:\d+: groups\[2\]\.ids\[1\]: particle id 3 out of range"):
        select_group(deck.groups[2], p.position, p.radius)


def test_empty_group(tmp_path):
    deck = deck_with(tmp_path, GROUPS)
    p = build_particles(deck)
    with pytest.raises(DeckError, match=r"deck\.yaml:23:\d+: groups\[3\]\.region: selects no particles"):
        select_group(deck.groups[3], p.position, p.radius)


def test_coincident_particles_are_an_input_error_naming_both(tmp_path):
    """Two centres in one place have no contact normal (the first force is NaN): an input error,
    not an instability."""
    (tmp_path / "specimen.csv").write_text("x,y,z,radius\n0,0,0,1\n3,0,0,1\n0,0,0,1\n")
    deck = deck_with(tmp_path, """\
        particles:
          - {material: oxide, file: specimen.csv}
        """)
    with pytest.raises(DeckError, match=r"deck\.yaml:10:\d+: particles\[0\]: particles 0 and 2 are at the same"):
        build_particles(deck)


def test_validate_reads_the_particle_files(tmp_path, monkeypatch):
    from click.testing import CliRunner

    from dembond.cli import main

    (tmp_path / "specimen.csv").write_text("x,y,z,radius\n0,0,0,1\nnot,a,number,1\n")
    deck_with(tmp_path, """\
        particles:
          - {material: oxide, file: specimen.csv}
        """)
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(main, ["validate", "deck.yaml"])
    assert result.exit_code == 2 and "specimen.csv:3: 'not' is not a number" in result.output


def test_a_lattice_spacing_far_too_small_is_refused_not_allocated(tmp_path):
    deck = lattice_deck(tmp_path, "fcc", (1.0, 1.0, 1.0), radius=1.0e-6, spacing=2.0e-6)
    with pytest.raises(DeckError, match=r"particles\[0\]\.lattice: the lattice would have about 3\.54e\+17 sites"):
        build_particles(deck)
