"""The examples in examples/ run as a user runs them, on small settings."""
import csv
import json
import os
import re
import subprocess
import sys

import pytest

import softgait

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def example(name, *args):
    env = dict(os.environ)
    p = subprocess.run([sys.executable, os.path.join(ROOT, "examples", name), *map(str, args)], capture_output=True,
                       text=True, env=env, check=False)
    assert p.returncode == 0, p.stdout + p.stderr
    return p.stdout


def test_cma_es_and_the_ga_are_compared_at_the_same_number_of_simulations(bundle_path, tmp_path):
    out = tmp_path / "cma.csv"
    line = example("cma_es.py", "--bundle", bundle_path, "--evaluations", 24, "--population", 6, "--steps", 300,
                   "--threads", 2, "--evolve", os.environ["SOFTGAIT_EVOLVE"], "--out", out)
    assert re.match(r"24 simulations of 300 steps on low: CMA-ES best \d+\.\d+ m, softgait's GA best \d+\.\d+ m", line)
    rows = list(csv.DictReader(out.open()))
    last = {r["optimiser"]: int(r["evaluations"]) for r in rows}
    assert last == {"cma-es": 24, "ga": 24}
    bests = [float(r["best"]) for r in rows if r["optimiser"] == "cma-es"]
    assert bests == sorted(bests)  # a best-so-far curve
    assert (tmp_path / "cma-best.json").exists()


def test_optuna_tunes_the_material_of_a_fixed_gait(bundle_path, tmp_path):
    out = tmp_path / "best.json"
    line = example("optuna_properties.py", "--bundle", bundle_path, "--trials", 5, "--steps", 300, "--out", out)
    own, best = map(float, re.search(r"its own material (\S+) m, the best (\S+) m", line).groups())
    assert best >= own
    # The gait is kept, only the material changed.
    tuned = softgait.Genome.read(str(out))
    assert (tuned.gait == softgait.random_genome(softgait.Bundle(bundle_path), 1).gait).all()


def test_analyse_run_plots_a_run_and_reproduces_its_best(evolve, bundle_path, tmp_path):
    config = tmp_path / "e.json"
    config.write_text(json.dumps({"population": 6, "generations": 4, "steps": 300, "generations_per_phase": 2,
                                  "schedule": [{"density": "low", "start_generation": 0},
                                               {"density": "medlow", "start_generation": 2}]}))
    assert evolve("run", bundle_path, "--config", config, "-o", tmp_path / "run", "--threads", 2).returncode == 0
    line = example("analyse_run.py", tmp_path / "run", "-o", tmp_path / "run.png")
    assert re.search(r"generation 2: low -> medlow: .* rank correlation -?\d\.\d\d", line)
    assert "simulated again" in line and (tmp_path / "run.png").stat().st_size > 10000


def test_user_fitness_scores_random_genomes(bundle_path):
    lines = example("user_fitness.py", "--bundle", bundle_path, "--genomes", 2, "--steps", 300).splitlines()
    assert len(lines) == 3
    for line in lines[1:]:
        seed, distance, forward, per_work = line.split()
        assert float(forward) <= float(distance) + 1e-12 and float(per_work) >= float(distance)
