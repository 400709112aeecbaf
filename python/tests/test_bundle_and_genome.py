"""Bundles as numpy arrays, genomes as dicts, files and flat vectors, and the errors of bad input."""
import json
import pathlib

import numpy as np
import pytest

import softgait


def test_bundle_lists_the_manifests_densities_and_their_meshes_as_arrays(bundle):
    manifest = bundle.manifest
    assert bundle.densities == [d["name"] for d in manifest["densities"]]
    for entry in manifest["densities"]:
        mesh = bundle.mesh(entry["name"])
        v, t, f = mesh["vertices"], mesh["tets"], mesh["boundary_faces"]
        counts = entry["counts"]
        assert v.dtype == np.float64 and v.shape == (counts["vertices"], 3)
        assert t.dtype == np.int64 and t.shape == (counts["tets"], 4)
        assert f.dtype == np.int64 and f.ndim == 2 and f.shape[1] == 3
        assert t.min() == 0 and t.max() == len(v) - 1 and f.max() < len(v)
        # Positively oriented tets, and a closed boundary: every edge in two faces.
        a, b, c, d = (v[t[:, k]] for k in range(4))
        assert (np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a)) > 0).all()
        edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        _, uses = np.unique(edges, axis=0, return_counts=True)
        assert (uses == 2).all()
        names = [m["name"] for m in mesh["muscles"]]
        assert names == bundle.muscles(entry["name"]) and len(names) == counts["muscles"]


def test_importing_softgait_does_not_import_pandas_and_a_bundle_pickles_as_its_path(bundle):
    import pickle
    import subprocess
    import sys

    code = "import sys, softgait; assert 'pandas' not in sys.modules, 'pandas imported'"
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert p.returncode == 0, p.stderr
    again = pickle.loads(pickle.dumps(bundle))
    assert again.path == bundle.path and again.hash == bundle.hash


def test_a_random_genome_is_the_one_eval_seed_draws(bundle, cli_eval):
    for seed in (7, 8):
        cli = cli_eval("--seed", seed, "--steps", 300, "--density", "medlow")
        py = softgait.simulate(bundle, softgait.random_genome(bundle, seed, "medlow"), "medlow", steps=300)
        assert py.distance == cli["distance"] and py.density == "medlow"


def test_a_genome_goes_through_dicts_files_and_pickles_unchanged(bundle, tmp_path):
    import pickle

    g = softgait.random_genome(bundle, 3)
    assert softgait.Genome.from_dict(g.to_dict()) == g
    path = tmp_path / "genome.json"
    g.write(path)  # str or os.PathLike, as everywhere
    assert softgait.Genome.read(str(path), bundle.muscles()) == g == softgait.Genome.read(path, bundle)
    assert softgait.Bundle(pathlib.Path(bundle.path)).hash == bundle.hash
    assert json.loads(path.read_text())["format"] == "softgait-genome"
    assert pickle.loads(pickle.dumps(g)) == g
    again = softgait.Genome(g.muscles, g.gait, g.properties)
    assert again == g and again.gait.shape == (16, 3) and again.gait.dtype == np.float64


def test_vectors_encode_every_gene_within_the_one_table_of_bounds(bundle):
    muscles = bundle.muscles()
    layout = softgait.gene_layout(muscles, "physical")
    assert len(layout) == 3 * len(muscles) + 4
    props = {p["name"]: p for p in softgait.material_properties()}
    assert list(props) == ["shear_modulus", "poisson_ratio", "damping", "friction"]
    for gene in layout[-4:]:
        assert (gene["lo"], gene["hi"], gene["unit"]) == (props[gene["name"]]["lo"], props[gene["name"]]["hi"],
                                                        props[gene["name"]]["unit"])
    assert (layout[0]["name"], (layout[0]["lo"], layout[0]["hi"])) == (muscles[0] + ".period",
                                                                        softgait.GAIT_BOUNDS["period"])
    rng = np.random.default_rng(5)
    for _ in range(20):
        u = rng.uniform(0, 1, len(layout))
        g = softgait.Genome.from_vector(u, bundle, "unit")
        np.testing.assert_allclose(g.to_vector("unit"), u, rtol=0, atol=1e-12)
        x = g.to_vector("physical")
        assert softgait.Genome.from_vector(x, muscles, "physical") == g  # exact in physical units
        lo, hi = softgait.gene_bounds(muscles, "physical")
        assert ((x >= lo) & (x <= hi)).all()
    # The corners of the unit cube are genomes too.
    for corner in (np.zeros(len(layout)), np.ones(len(layout))):
        softgait.Genome.from_vector(corner, muscles)
    # A physical phase past its period is the same wave a period earlier.
    x = softgait.random_genome(bundle, 1).to_vector("physical")
    x2 = x.copy()
    x2[2] = x[2] + x[0] if x[2] + x[0] <= softgait.GAIT_BOUNDS["period"][1] else x[2]
    assert softgait.Genome.from_vector(x2, muscles, "physical").gait[0, 2] == pytest.approx(x[2], abs=1e-12)


def test_bad_input_raises_the_one_line_errors_of_the_command_line(bundle, bundle_path, tmp_path):
    with pytest.raises(softgait.Error, match="bundle.json"):
        softgait.Bundle(str(tmp_path / "missing.bundle"))
    with pytest.raises(softgait.Error, match=r'no density "huge", expected one of: low, medlow'):
        bundle.mesh("huge")
    g = softgait.random_genome(bundle, 2)
    with pytest.raises(softgait.Error, match='no density "huge"'):
        softgait.simulate(bundle, g, "huge", steps=10)
    with pytest.raises(softgait.Error, match=r"gait: has 15 muscle waves, expected 16"):
        short = g.to_dict()
        short["gait"] = short["gait"][:15]
        softgait.simulate(bundle, softgait.Genome.from_dict(short), steps=10)
    d = g.to_dict()
    d["properties"]["friction"] = 9.0
    with pytest.raises(softgait.Error, match=r"properties\.friction: 9 is out of bounds, expected a value in \[0\.05, 1\.5\]"):
        softgait.Genome.from_dict(d)
    layout = softgait.gene_layout(bundle)
    with pytest.raises(softgait.Error, match=r"gene 1 \(" + layout[1]["name"] + r"\): 1\.5 is out of bounds"):
        v = np.full(len(layout), 0.5)
        v[1] = 1.5
        softgait.Genome.from_vector(v, bundle)
    with pytest.raises(softgait.Error, match="gene vector: 3 genes, expected 52"):
        softgait.Genome.from_vector([0.5, 0.5, 0.5], bundle)
    with pytest.raises(softgait.Error, match="unknown property"):
        softgait.Genome(g.muscles, g.gait, {"stiffness": 1.0})
    with pytest.raises(softgait.Error, match=r"^simulate\(\): steps: expected an integer in \[1, 100000000\], found 0"):
        softgait.simulate(bundle, g, steps=0)
    with pytest.raises(softgait.Error, match="config dict"):
        softgait.simulate(bundle, g, config={"no_such_key": 1})
    with pytest.raises(softgait.Error, match="config dict: .*expected finite numbers"):
        softgait.simulate(bundle, g, config={"substeps": float("nan")})
    with pytest.raises(softgait.Error, match="config: expected a path, a dict of experiment keys or None, found int"):
        softgait.simulate(bundle, g, config=5)
    with pytest.raises(softgait.Error, match=r"properties\.damping: nan is out of bounds"):
        softgait.Genome(g.muscles, g.gait, {"damping": float("nan")})
    with pytest.raises(softgait.Error, match=r"properties\.damping: expected a number, found str"):
        softgait.Genome(g.muscles, g.gait, {"damping": "low"})
    with pytest.raises(softgait.Error, match=r"gait: an array of shape \(16, 2\), expected \(16, 3\)"):
        softgait.Genome(g.muscles, g.gait[:, :2])
    with pytest.raises(softgait.Error, match=r"gene vector: an array of shape \(2, 26\), expected a 1-D array"):
        softgait.Genome.from_vector(np.zeros((2, 26)), bundle)
    with pytest.raises(softgait.Error, match="muscles: expected a list of muscle names or a Bundle, found int"):
        softgait.gene_layout(3)
    with pytest.raises(softgait.Error, match="bundle: expected a path"):
        softgait.Bundle(42)
    d_nan = g.to_dict()
    d_nan["gait"][0]["period"] = float("inf")
    with pytest.raises(softgait.Error, match="genome dict: .*expected finite numbers"):
        softgait.Genome.from_dict(d_nan)
    with pytest.raises(softgait.Error, match="scale"):
        g.to_vector("percent")
    with pytest.raises(softgait.Error, match="record_every"):
        softgait.simulate(bundle, g, steps=5, record_every=-1)
    with pytest.raises(softgait.Error, match="threads"):
        softgait.evaluate(bundle, [g], steps=5, threads=-2)
    # A wrong genome among many is named by its index.
    with pytest.raises(softgait.Error, match=r"genomes\[1\]: genome: gait\[0\]\.muscle: is \"tail\""):
        other = g.to_dict()
        other["gait"][0]["muscle"] = "tail"
        softgait.evaluate(bundle, [g, softgait.Genome.from_dict(other)], steps=5)
