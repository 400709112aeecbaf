"""A run folder from softgait-evolve run, read into pandas, and the evolver's own evaluations."""
import json

import pytest

import softgait


@pytest.fixture(scope="module")
def run_dir(evolve, bundle_path, tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "run"
    config = tmp_path_factory.mktemp("cfg") / "experiment.json"
    config.write_text(json.dumps({"population": 6, "generations": 4, "steps": 300, "generations_per_phase": 2,
                                  "schedule": [{"density": "low", "start_generation": 0},
                                               {"density": "medlow", "start_generation": 2}]}))
    p = evolve("run", bundle_path, "--config", config, "-o", out, "--threads", 2)
    assert p.returncode == 0, p.stderr
    return out


def test_read_run_gives_the_log_events_switches_and_best(run_dir):
    run = softgait.read_run(run_dir)
    assert list(run.log.columns[:5]) == ["generation", "phase", "density", "best", "mean"]
    assert len(run.log) == 4 and list(run.log["density"]) == ["low", "low", "medlow", "medlow"]
    assert set(run.events["event"]) >= {"phase", "mesh"}
    assert list(run.mesh_switches[["from", "to"]].iloc[0]) == ["low", "medlow"]
    assert run.mesh_switches["rank_correlation"].notna().all()
    assert run.best["fitness"] == run.log["best"].iloc[-1] or run.best["fitness"] >= run.log["best"].max()
    assert run.config["population"] == 6 and isinstance(run.best_genome, softgait.Genome)


def test_the_best_genome_simulates_to_the_fitness_the_evolver_gave_it(run_dir, bundle):
    run = softgait.read_run(run_dir)
    r = softgait.simulate(bundle, run.best_genome, run.best["density"], config=str(run_dir / "config.json"))
    assert r.fitness == run.best["fitness"]


def test_individuals_are_every_member_of_every_generation_and_their_genomes_simulate_to_their_fitness(run_dir, bundle):
    run = softgait.read_run(run_dir)
    ind = run.individuals
    assert ind.groupby("generation")["simulated"].sum().tolist() == run.log["evaluations"].tolist()
    on_own_mesh = ind[ind["density"] == ind["generation"].map(run.log.set_index("generation")["density"])]
    assert on_own_mesh.groupby("generation")["fitness"].max().tolist() == run.log["best"].tolist()
    assert (on_own_mesh.groupby("generation").size() == 6).all()
    assert set(ind["genome"]) == set(run.genomes)
    row = ind[ind["simulated"] & ind["parent_a"].notna()].iloc[0]
    genome = run.genomes[row["genome"]]
    assert genome.hash == row["genome"]
    r = softgait.simulate(bundle, genome, row["density"], config=str(run_dir / "config.json"))
    assert r.fitness == row["fitness"]


def test_a_damaged_run_folder_raises_the_readers_error(run_dir, tmp_path):
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "log.csv").write_text("generation,best,mean\n0,1.0,oops\n1,2")
    (broken / "config.json").write_text("{}")
    with pytest.raises(softgait.Error, match=r"log.csv:2"):
        softgait.read_run(broken)
    with pytest.raises(softgait.Error, match="nothing: run folder not found"):
        softgait.read_run(tmp_path / "nothing")
