"""simulate() and evaluate() against the command line, the evolver, threads and the trajectory."""
import json
import threading
import time

import numpy as np
import pytest

import softgait

STEPS = 600


def test_simulate_equals_eval_bit_for_bit_on_files_and_configs(bundle, cli_eval, bundle_path, tmp_path):
    g = softgait.random_genome(bundle, 11)
    path = tmp_path / "g.json"
    g.write(str(path))
    config = {"substeps": 3, "ground_contact": "coulomb"}
    (tmp_path / "config.json").write_text(json.dumps(config))
    for density in ("low", "medlow"):
        cli = cli_eval("--genome", path, "--density", density, "--steps", STEPS, "--config", tmp_path / "config.json")
        from_file = softgait.simulate(bundle, g, density, steps=STEPS, config=str(tmp_path / "config.json"))
        from_dict = softgait.simulate(bundle, g, density, steps=STEPS, config=config)
        assert from_file.distance == cli["distance"] and from_file.fitness == cli["fitness"]
        assert from_dict.distance == cli["distance"]
        assert (from_file.status, from_file.substeps, from_file.steps) == (cli["status"], cli["substeps"], STEPS)
    # The default settings are eval's too.
    assert softgait.simulate(bundle, g, steps=STEPS).distance == cli_eval("--genome", path, "--steps", STEPS)["distance"]


def test_evaluate_gives_the_same_results_in_input_order_on_any_number_of_threads(bundle):
    genomes = [softgait.random_genome(bundle, s) for s in range(20, 26)]
    one = softgait.evaluate(bundle, genomes, steps=STEPS, threads=1)
    two = softgait.evaluate(bundle, genomes, steps=STEPS, threads=2)
    alone = [softgait.simulate(bundle, g, steps=STEPS) for g in genomes]
    for a, b, c in zip(one, two, alone):
        assert a.distance == b.distance == c.distance
        assert (a.final_positions == b.final_positions).all()
    assert len({r.distance for r in one}) == len(genomes)  # six genomes, six answers


def test_the_trajectory_is_the_simulation_step_by_step(bundle):
    g = softgait.random_genome(bundle, 4)
    r = softgait.simulate(bundle, g, steps=STEPS, record_every=250)
    t = r.trajectory
    assert t.time.shape == (STEPS + 1,) and t.com.shape == (STEPS + 1, 3)
    assert t.activations.shape == (STEPS + 1, 16) and t.activations.dtype == np.bool_
    assert list(t.frame_steps) == [0, 250, 500, STEPS]
    assert t.positions.shape == (4, len(bundle.mesh()["vertices"]), 3)
    # The last centre of mass is the result's, and its horizontal move is the distance.
    assert (t.com[0] == r.com_start).all() and (t.com[-1] == r.com_end).all()
    assert np.hypot(*(t.com[-1] - t.com[0])[[0, 2]]) == r.distance
    assert (t.positions[-1] == r.final_positions).all()
    assert (t.positions[0] == bundle.mesh()["vertices"]).all()
    # Per-step moves add up to the path length.
    steps = np.hypot(np.diff(t.com[:, 0]), np.diff(t.com[:, 2]))
    assert steps.sum() == pytest.approx(r.path_length, rel=1e-12)
    # A muscle pulls while ((t - phase) / period) mod 1 < duty.
    period, duty, phase = g.gait.T
    expected = np.mod((t.time[:, None] - phase) / period, 1.0) < duty
    assert (expected == t.activations).mean() > 0.999
    # Recording does not change the simulation.
    assert softgait.simulate(bundle, g, steps=STEPS).distance == r.distance
    assert softgait.simulate(bundle, g, steps=STEPS, record_every=0).trajectory.positions.shape == (0, 0, 3)


def test_a_nudged_start_moves_the_first_frame_and_not_the_result_much(bundle):
    g = softgait.random_genome(bundle, 4)
    base = softgait.simulate(bundle, g, steps=STEPS)
    moved = softgait.simulate(bundle, g, steps=STEPS, record_every=STEPS, start_offset=(1e-6, 0, 0))
    assert moved.trajectory.positions[0][0][0] == bundle.mesh()["vertices"][0][0] + 1e-6
    assert moved.distance == pytest.approx(base.distance, abs=1e-3)


def test_a_user_fitness_scores_the_trajectory(bundle):
    """The docs' example: distance along +x only, and distance per unit of muscle work."""
    g = softgait.random_genome(bundle, 9)
    r = softgait.simulate(bundle, g, steps=STEPS, record_every=0)
    com = r.trajectory.com
    forward = com[-1, 0] - com[0, 0]
    assert forward == pytest.approx(r.distance * np.cos(r.heading), rel=1e-9, abs=1e-12)
    assert abs(forward) <= r.distance


def test_simulate_releases_the_interpreter_while_it_runs(bundle):
    g = softgait.random_genome(bundle, 5)
    done = threading.Event()
    result = {}

    def work():
        result["r"] = softgait.simulate(bundle, g, "medlow", steps=3 * STEPS)
        done.set()

    worker = threading.Thread(target=work)
    worker.start()
    # This loop runs between its turns only while the simulation has let go of the interpreter: held,
    # the longest pause would be the whole simulation.
    longest, last = 0.0, time.perf_counter()
    while not done.is_set():
        now = time.perf_counter()
        longest, last = max(longest, now - last), now
    worker.join()
    assert result["r"].steps_done == 3 * STEPS
    assert longest < 0.5 * result["r"].seconds, (longest, result["r"].seconds)


def test_the_trajectory_of_a_diverged_or_retried_run_is_the_run_that_counts(bundle):
    g = softgait.random_genome(bundle, 4)
    # A body that may not sink at all diverges (gives way, not retried) within the first steps.
    sinks = softgait.simulate(bundle, g, steps=STEPS, config={"divergence": {"min_com_height_ratio": 0.9999}},
                              record_every=7)
    # A speed limit no node keeps is a numerical blow-up at step 1 of every attempt, retried up to 16.
    blows = softgait.simulate(bundle, g, steps=STEPS, config={"divergence": {"max_speed": 1e-9}}, record_every=7)
    for r in (sinks, blows):
        t = r.trajectory
        assert r.status == "diverged" and r.steps_done < STEPS
        assert t.com.shape == (r.steps_done + 1, 3) and (t.com[-1] == r.com_end).all()
        assert t.frame_steps[-1] == r.steps_done and (t.positions[-1] == r.final_positions).all()
    assert sinks.steps_done > 1 and not sinks.retried
    assert blows.steps_done == 1 and blows.retried and blows.substeps == 16


def test_problem_is_a_pygmo_style_search_whose_fitness_is_minus_the_distance(bundle):
    p = softgait.Problem(bundle, "low", steps=STEPS, threads=2)
    lo, hi = p.get_bounds()
    assert len(lo) == len(hi) == p.dimension == 3 * 16 + 4 and p.get_nobj() == 1
    xs = np.random.default_rng(2).uniform(lo, hi, (3, p.dimension))
    one = [p.fitness(x)[0] for x in xs]
    assert list(p.batch_fitness(xs.ravel())) == one
    assert one[0] == -softgait.simulate(bundle, p.genome(xs[0]), "low", steps=STEPS).distance
