"""A run folder in pandas: fitness per generation plotted with matplotlib, the mesh switches and
how well the coarse mesh predicted the fine one.

    PYTHONPATH=build/python python3 examples/analyse_run.py out/run -o run.png

Prints one line per mesh switch (best before and after, their ratio, the rank correlation of the
population's fitness on the two meshes) and the best genome's distance simulated again.
"""
import argparse
import sys

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402

import softgait  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", help="run folder (softgait-evolve run -o RUN)")
    ap.add_argument("-o", "--out", default="run.png")
    ap.add_argument("--bundle", default=None, help="bundle (default: the one the run recorded)")
    args = ap.parse_args(argv)
    run = softgait.read_run(args.run)
    log = run.log

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(log["generation"], log["best"], label="best")
    ax.plot(log["generation"], log["mean"], label="mean", alpha=0.7)
    for _, s in run.mesh_switches.iterrows():
        ax.axvline(s["generation"], color="grey", linestyle="--")
        ax.annotate(f"{s['from']} -> {s['to']}", (s["generation"], log["best"].max()), rotation=90, fontsize=8,
                    va="top", ha="right")
    ax.set_xlabel("generation")
    ax.set_ylabel("distance (m)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)

    for _, s in run.mesh_switches.iterrows():
        print(f"generation {s['generation']}: {s['from']} -> {s['to']}: best {s['best_before']:.3f} -> "
              f"{s['best_after']:.3f} m (ratio {s['transfer_ratio']:.2f}), rank correlation "
              f"{s['rank_correlation']:.2f}")
    bundle = softgait.Bundle(args.bundle or run.config["bundle"])
    again = softgait.simulate(bundle, run.best_genome, run.best["density"], config=f"{args.run}/config.json")
    print(f"best of {len(log)} generations: {run.best['fitness']:.3f} m on {run.best['density']}, "
          f"simulated again {again.fitness:.3f} m; plot {args.out}")
    return 0 if again.fitness == run.best["fitness"] else 1


if __name__ == "__main__":
    sys.exit(main())
