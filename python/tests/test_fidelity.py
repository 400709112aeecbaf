"""softgait.fidelity: the densities compared as `softgait-evolve fidelity --json` compares them."""
import json

import pytest

import softgait


def test_fidelity_is_the_commands_report(bundle, bundle_path, evolve):
    args = dict(densities=["low", "medlow"], modes=2, settle_steps=30, fire_steps=20)
    ours = softgait.fidelity(bundle, material={"friction": 0.5}, **args)
    p = evolve("fidelity", bundle_path, "--densities", "low,medlow", "--modes", 2, "--settle-steps", 30,
               "--fire-steps", 20, "--friction", 0.5, "--json")
    assert p.returncode == 0, p.stderr
    assert ours == json.loads(p.stdout)
    assert [d["density"] for d in ours["densities"]] == ["low", "medlow"]
    assert ours["reference"] == "medlow"
    assert all(len(d["modes"]) == 2 for d in ours["densities"])
    # Another material is another measurement.
    assert softgait.fidelity(bundle, **args) != ours


def test_fidelity_refuses_what_the_command_refuses(bundle):
    with pytest.raises(softgait.Error, match="material.stiffness: unknown property"):
        softgait.fidelity(bundle, densities=["low"], material={"stiffness": 1.0})
    with pytest.raises(softgait.Error, match="reference density"):
        softgait.fidelity(bundle, densities=["low"], reference="med", modes=0)
    with pytest.raises(softgait.Error, match="vibration modes"):
        softgait.fidelity(bundle, densities=["low"], modes=-1)
