"""A fitness of your own from the trajectory: distance along +x only, and distance per unit of
muscle work (the fraction of time the muscles pull), for a few random genomes.

    PYTHONPATH=build/python python3 examples/user_fitness.py --genomes 8

simulate(record_every=0) keeps the centre of mass and every muscle's activation at every step;
record_every=N adds the node positions every N steps.
"""
import argparse
import sys

import softgait
from _common import default_bundle


def forward_distance(result):
    """Metres the centre of mass moved along +x (walking backwards or sideways scores nothing)."""
    com = result.trajectory.com
    return max(0.0, com[-1, 0] - com[0, 0])


def distance_per_work(result):
    """Distance over the mean fraction of muscles pulling: a lazier gait that goes as far wins."""
    work = result.trajectory.activations.mean()
    return result.distance / work if work > 0 else 0.0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bundle", default=None)
    ap.add_argument("--genomes", type=int, default=8)
    ap.add_argument("--density", default="low")
    ap.add_argument("--steps", type=int, default=8000)
    args = ap.parse_args(argv)
    bundle = softgait.Bundle(args.bundle or default_bundle())
    print("seed  distance (m)  along +x (m)  per work (m)")
    for seed in range(1, args.genomes + 1):
        r = softgait.simulate(bundle, softgait.random_genome(bundle, seed, args.density), args.density,
                              steps=args.steps, record_every=0)
        print(f"{seed:4d}  {r.distance:12.3f}  {forward_distance(r):12.3f}  {distance_per_work(r):12.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
