"""Benchmark (not a test): what the Python module adds to an evaluation. For each genome, side by
side and alternating: softgait.evaluate([genome], threads=1) timed around the call in Python, and
the simulation time `softgait-evolve eval --json` reports for the same genome (its "seconds", the
simulate() call alone). Prints each pair and the median ratio (docs/performance.md, Python).

    PYTHONPATH=build/python /usr/bin/python3 python/bench/overhead.py BUNDLE build/evolver/softgait-evolve
"""
import argparse
import json
import statistics
import subprocess
import tempfile
import time

import softgait


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("bundle")
    ap.add_argument("evolve")
    ap.add_argument("--density", default="low")
    ap.add_argument("--steps", type=int, default=8000)
    ap.add_argument("--genomes", type=int, default=8)
    args = ap.parse_args()
    bundle = softgait.Bundle(args.bundle)
    ratios = []
    print("seed  python s  c++ s  ratio")
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(101, 101 + args.genomes):
            g = softgait.random_genome(bundle, seed, args.density)
            path = f"{tmp}/g.json"
            g.write(path)
            out = subprocess.run([args.evolve, "eval", args.bundle, "--genome", path, "--density", args.density,
                                  "--steps", str(args.steps), "--json"], capture_output=True, text=True, check=True)
            cpp = json.loads(out.stdout)
            t0 = time.perf_counter()
            r = softgait.evaluate(bundle, [g], args.density, steps=args.steps, threads=1)[0]
            py = time.perf_counter() - t0
            assert r.distance == cpp["distance"], (r.distance, cpp["distance"])
            ratios.append(py / cpp["seconds"])
            print(f"{seed:4d}  {py:8.3f}  {cpp['seconds']:5.3f}  {ratios[-1]:.4f}")
    print(f"median ratio python / c++ over {len(ratios)} genomes ({args.steps} steps on {args.density}): "
          f"{statistics.median(ratios):.4f}")


if __name__ == "__main__":
    main()
