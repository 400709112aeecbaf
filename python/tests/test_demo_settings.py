"""The README's demo settings (assets/quadruped/demo.json) show evolution improving: its best
distance rises several times over the generations on low, not flat as under the old settings."""
import pathlib

import softgait

DEMO = pathlib.Path(__file__).resolve().parents[2] / "assets" / "quadruped" / "demo.json"


def test_the_demo_runs_best_grows_on_low(evolve, bundle_path, tmp_path):
    p = evolve("run", bundle_path, "--config", DEMO, "-o", tmp_path / "run", "--threads", 2, "--generations", 9)
    assert p.returncode == 0, p.stderr
    best = softgait.read_run(tmp_path / "run").log["best"].tolist()
    assert len(best) == 9
    rises = sum(b > a for a, b in zip(best, best[1:]))
    assert rises >= 4 and best[-1] > 2 * best[0], best
