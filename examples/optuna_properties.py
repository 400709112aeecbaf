"""Tune the body's material for a fixed gait with Optuna (python3-optuna): which shear modulus,
Poisson's ratio, damping and friction carry this gait farthest?

    PYTHONPATH=build/python python3 examples/optuna_properties.py --genome run1/best.json --trials 100

Each trial simulates the gait with one material, drawn by Optuna's TPE sampler within the bounds
softgait's evolution uses (softgait.material_properties()). Prints the gait's distance with its
own material and with the best one found, and writes that genome to --out.
"""
import argparse
import sys

import optuna

import softgait
from _common import default_bundle


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bundle", default=None)
    ap.add_argument("--genome", default=None, help="genome file whose gait to keep (default: random genome --seed)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--density", default="low")
    ap.add_argument("--steps", type=int, default=8000)
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--out", default="optuna-best.json")
    args = ap.parse_args(argv)
    bundle = softgait.Bundle(args.bundle or default_bundle())
    muscles = bundle.muscles(args.density)
    start = (softgait.Genome.read(args.genome, muscles) if args.genome
             else softgait.random_genome(bundle, args.seed, args.density))

    def with_material(properties):
        return softgait.Genome(muscles, start.gait, properties)

    def objective(trial):
        properties = {p["name"]: trial.suggest_float(p["name"], p["lo"], p["hi"])
                      for p in softgait.material_properties()}
        r = softgait.simulate(bundle, with_material(properties), args.density, steps=args.steps)
        trial.set_user_attr("status", r.status)
        return r.fitness

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.TPESampler(seed=args.seed))
    study.enqueue_trial(start.properties)  # the gait's own material first
    study.optimize(objective, n_trials=args.trials)

    own = study.trials[0].value
    best = with_material(study.best_params)
    best.write(args.out)
    shown = ", ".join(f"{k} {v:.4g}" for k, v in study.best_params.items())
    print(f"{args.trials} materials for one gait on {args.density} ({args.steps} steps): its own material "
          f"{own:.3f} m, the best {study.best_value:.3f} m ({shown}; {args.out})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
