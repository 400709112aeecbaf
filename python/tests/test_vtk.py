"""replay --vtk and softgait-author export --format vtk, read back with meshio (what ParaView reads)."""
import csv
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

import softgait


@pytest.fixture(scope="module")
def replay_dir(evolve, bundle_path, tmp_path_factory):
    out = tmp_path_factory.mktemp("replay")
    genome = out / "genome.json"
    softgait.random_genome(softgait.Bundle(bundle_path), 3).write(str(genome))
    p = evolve("replay", genome, bundle_path, "--density", "low", "--steps", 120, "--fps", 30,
               "--vtk", "--no-mp4", "--no-frames", "-o", out)
    assert p.returncode == 0, p.stderr
    return out


def test_replay_vtk_is_a_time_series_of_the_mesh_with_velocity_strain_and_muscle_activation(replay_dir, bundle):
    mesh = bundle.mesh("low")
    collection = ET.parse(replay_dir / "replay.pvd").getroot().find("Collection")
    frames = [(float(d.get("timestep")), d.get("file")) for d in collection.findall("DataSet")]
    assert len(frames) == 61 and frames[0][0] == 0 and all(a[0] < b[0] for a, b in zip(frames, frames[1:]))
    assert not (replay_dir / "frames").exists()  # --no-frames
    with open(replay_dir / "vtk" / "muscles.csv", newline="") as f:
        names = [row["name"] for row in csv.DictReader(f)]
    assert names == [m["name"] for m in mesh["muscles"]]
    first, last = (meshio.read(replay_dir / frames[i][1]) for i in (0, -1))
    for m in (first, last):
        assert m.cells_dict["tetra"].shape == mesh["tets"].shape and (m.cells_dict["tetra"] == mesh["tets"]).all()
        assert m.cells_dict["line"].shape == (len(names), 2)
        assert list(m.cell_data["muscle_index"][1]) == list(range(len(names)))
        assert set(m.cell_data["activation"][1]) <= {0.0, 1.0} and np.isnan(m.cell_data["activation"][0]).all()
        assert m.point_data["velocity"].shape == mesh["vertices"].shape
    # At rest: no strain, no volume change, no velocity; moving, all three.
    assert np.allclose(first.points - first.points.mean(0), mesh["vertices"] - mesh["vertices"].mean(0))
    assert np.abs(first.cell_data["strain"][0]).max() < 1e-12
    assert np.abs(first.cell_data["volume_change"][0]).max() < 1e-12
    assert not first.point_data["velocity"].any()
    assert last.cell_data["strain"][0].max() > 1e-3 and np.abs(last.point_data["velocity"]).max() > 1e-3
    # volume_change is det F - 1: a tet's deformed volume over its rest volume, less 1.
    t = mesh["tets"][0]
    volume = lambda p: np.linalg.det(np.stack([p[t[1]] - p[t[0]], p[t[2]] - p[t[0]], p[t[3]] - p[t[0]]]))
    assert last.cell_data["volume_change"][0][0] == pytest.approx(volume(last.points) / volume(mesh["vertices"]) - 1,
                                                                 abs=1e-9)


def test_export_vtk_carries_the_muscles_as_named_line_cells(author, bundle_path, bundle, tmp_path):
    p = author("export", bundle_path, "--density", "medlow", "--format", "vtk", "-o", tmp_path / "medlow.vtk")
    assert p.returncode == 0, p.stderr
    m = meshio.read(tmp_path / "medlow.vtk")
    mesh = bundle.mesh("medlow")
    assert (m.cells_dict["tetra"] == mesh["tets"]).all() and np.allclose(m.points, mesh["vertices"])
    lines = m.cells_dict["line"]
    assert [tuple(v) for v in lines] == [tuple(mu["vertices"]) for mu in mesh["muscles"]]
    with open(tmp_path / "medlow.muscles.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["name"] for r in rows] == [mu["name"] for mu in mesh["muscles"]]
    assert [int(i) for i in m.cell_data["muscle_index"][1]] == [int(r["muscle_index"]) for r in rows]
