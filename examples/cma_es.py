"""Evolve a gait and the material with CMA-ES (python3-cmaes) on the shipped robot, and compare it
with softgait's own genetic algorithm at the same number of simulations.

    PYTHONPATH=build/python python3 examples/cma_es.py --evaluations 400 --steps 8000

CMA-ES searches the unit cube of Genome.to_vector("unit") (all 3 M + 4 genes at once); the GA
co-evolves the gait and the properties in alternating phases (softgait-evolve run). Both score
distance on one density; a diverged simulation scores as the worst. Prints the best distance of
each after the same number of simulations and writes the curves to --out (CSV).
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile

import numpy as np
from cmaes import CMA

import softgait
from _common import default_bundle, evolve_program


def run_cma(bundle, density, steps, evaluations, seed, threads):
    muscles = bundle.muscles(density)
    n = len(softgait.gene_layout(muscles))
    optimizer = CMA(mean=np.full(n, 0.5), sigma=0.25, bounds=np.array([[0.0, 1.0]] * n), seed=seed)
    best, best_genome, curve, used = -np.inf, None, [], 0
    while used < evaluations:
        xs = [np.clip(optimizer.ask(), 0.0, 1.0) for _ in range(optimizer.population_size)]
        xs = xs[: evaluations - used]
        genomes = [softgait.Genome.from_vector(x, muscles) for x in xs]
        results = softgait.evaluate(bundle, genomes, density, steps=steps, threads=threads)
        for x, g, r in zip(xs, genomes, results):
            used += 1
            if r.fitness > best:
                best, best_genome = r.fitness, g
            curve.append((used, best))
        if len(xs) == optimizer.population_size:  # CMA-ES learns from whole generations only
            optimizer.tell([(x, -r.fitness) for x, r in zip(xs, results)])
    return best, best_genome, curve


def run_ga(bundle, density, steps, evaluations, seed, threads, population, evolve):
    """softgait's GA on the same density and steps, for about `evaluations` simulations."""
    with tempfile.TemporaryDirectory() as tmp:
        config = os.path.join(tmp, "experiment.json")
        cull = 0.5  # each generation after the first simulates cull x population children
        per_generation = max(2, int(round(population * cull)))
        generations = 1 + -(-(evaluations - population) // per_generation)
        with open(config, "w") as f:
            json.dump({"population": population, "generations": max(1, generations), "steps": steps, "seed": seed,
                       "cull_fraction": cull, "schedule": [{"density": density, "start_generation": 0}]}, f)
        out = os.path.join(tmp, "run")
        p = subprocess.run([evolve, "run", bundle.path, "--config", config, "-o", out, "--threads", str(threads)],
                           capture_output=True, text=True)
        if p.returncode != 0:
            raise SystemExit(p.stderr.strip())
        log = softgait.read_run(out).log
    curve, used, best = [], 0, -np.inf
    for _, row in log.iterrows():
        if used >= evaluations:
            break
        used += int(row["evaluations"])
        best = max(best, row["best"])
        curve.append((used, best))
    return best, curve


def best_at(curve, evaluations):
    """The best fitness found within `evaluations` simulations."""
    return max((b for used, b in curve if used <= evaluations), default=float("nan"))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bundle", default=None)
    ap.add_argument("--density", default="low")
    ap.add_argument("--steps", type=int, default=8000)
    ap.add_argument("--evaluations", type=int, default=400, help="simulations each optimiser may run")
    ap.add_argument("--population", type=int, default=40, help="the GA's population")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--evolve", default=None, help="softgait-evolve (default: the build's)")
    ap.add_argument("--out", default="cma_es.csv")
    args = ap.parse_args(argv)
    bundle = softgait.Bundle(args.bundle or default_bundle())

    cma_best, cma_genome, cma_curve = run_cma(bundle, args.density, args.steps, args.evaluations, args.seed,
                                              args.threads)
    ga_best, ga_curve = run_ga(bundle, args.density, args.steps, args.evaluations, args.seed, args.threads,
                               args.population, args.evolve or evolve_program())
    budget = min(cma_curve[-1][0], ga_curve[-1][0])
    with open(args.out + ".tmp", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["optimiser", "evaluations", "best"])
        w.writerows([("cma-es", e, b) for e, b in cma_curve] + [("ga", e, b) for e, b in ga_curve])
    os.replace(args.out + ".tmp", args.out)
    cma_genome.write(os.path.splitext(args.out)[0] + "-best.json")
    print(f"{budget} simulations of {args.steps} steps on {args.density}: "
          f"CMA-ES best {best_at(cma_curve, budget):.3f} m, softgait's GA best {best_at(ga_curve, budget):.3f} m "
          f"(curves: {args.out})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
