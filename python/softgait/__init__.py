"""softgait from Python: bundles, genomes, simulations and run folders (docs/python.md).

The simulation, the genome's checks and bounds, and every error message are softgait's C++
libraries (the extension module softgait._softgait); this package adds run folders as pandas
DataFrames, importing pandas only when read_run is called.
"""
import json
import math
import os
from dataclasses import dataclass

from softgait._softgait import (  # noqa: F401  (the public API)
    GAIT_BOUNDS,
    Bundle,
    Error,
    Genome,
    Result,
    Trajectory,
    __version__,
    commit,
    evaluate,
    fidelity,
    gene_layout,
    material_properties,
    random_genome,
    simulate,
    usable_cpus,
)
from softgait import _softgait

__all__ = [
    "GAIT_BOUNDS", "Bundle", "Error", "Genome", "Problem", "Result", "Run", "Trajectory", "commit", "evaluate",
    "fidelity", "gene_bounds", "gene_layout", "material_properties", "random_genome", "read_run", "simulate",
    "usable_cpus",
]


def gene_bounds(muscles, scale="unit"):
    """(lo, hi) numpy arrays of the flat gene vector's bounds, in gene_layout's order."""
    import numpy as np

    layout = gene_layout(muscles, scale)
    return np.array([g["lo"] for g in layout]), np.array([g["hi"] for g in layout])


class Problem:
    """A gait-and-material search on one density in the shape of a pygmo user-defined problem:
    get_bounds(), fitness(x) and batch_fitness(xs) over the flat gene vector (Genome.to_vector).
    Fitness is minimised, so it is minus the distance (a diverged simulation: +1e9)."""

    def __init__(self, bundle, density=None, steps=None, config=None, scale="unit", threads=0):
        self.bundle = bundle if isinstance(bundle, Bundle) else Bundle(bundle)
        self.density = density or self.bundle.densities[0]
        self.muscles = self.bundle.muscles(self.density)
        self.steps, self.config, self.scale, self.threads = steps, config, scale, threads
        self.dimension = len(gene_layout(self.muscles, scale))

    def get_bounds(self):
        lo, hi = gene_bounds(self.muscles, self.scale)
        return list(lo), list(hi)

    def get_nobj(self):
        return 1

    def get_name(self):
        return f"softgait {self.density}"

    def genome(self, x):
        """The genome the vector x encodes."""
        return Genome.from_vector(x, self.muscles, self.scale)

    def fitness(self, x):
        r = simulate(self.bundle, self.genome(x), self.density, steps=self.steps, config=self.config)
        return [-r.fitness]

    def batch_fitness(self, dvs):
        """Fitness of len(dvs) / dimension vectors laid end to end (pygmo's batch evaluation), on
        `threads` threads."""
        import numpy as np

        xs = np.asarray(dvs, dtype=float).reshape(-1, self.dimension)
        results = evaluate(self.bundle, [self.genome(x) for x in xs], self.density, steps=self.steps,
                           config=self.config, threads=self.threads)
        return np.array([-r.fitness for r in results])


@dataclass
class Run:
    """A run folder read into pandas: log (a row a generation), events (a row an event), the mesh
    switches (generation, from, to, transfer_ratio, rank_correlation, ...), the best genome and
    its fields (fitness, density, generation), config.json as a dict, individuals.csv (a row a
    member evaluated; an empty DataFrame for a run made before it existed) and genomes.jsonl as a dict from the
    genome column's hash to its Genome."""

    path: str
    config: dict
    log: "object"
    events: "object"
    mesh_switches: "object"
    best: dict
    best_genome: Genome
    individuals: "object"
    genomes: dict


def read_run(path):
    """Read a run folder (softgait-evolve run -o PATH) into a Run of pandas DataFrames. The folder
    is checked by softgait's own reader first, so a damaged file raises softgait.Error naming it."""
    import io

    import pandas as pd

    files = _softgait._run_files(os.fspath(path))
    log = pd.read_csv(io.StringIO("\n".join(files["log_lines"]) + "\n"), float_precision="round_trip")
    events = [json.loads(line) for line in files["event_lines"] if line.strip()]
    with open(files["config"], encoding="utf-8") as f:
        config = json.load(f)
    best, best_genome = {}, None
    if os.path.exists(files["best"]):
        with open(files["best"], encoding="utf-8") as f:
            best = json.load(f)
        best_genome = Genome.from_dict(best)
    switches = pd.DataFrame(files["mesh_switches"],
                            columns=["generation", "from", "to", "transfer_ratio", "best_before", "best_after",
                                     "rank_correlation", "simulations_from", "from_log"])
    for column in ("transfer_ratio", "best_before", "best_after", "rank_correlation"):
        switches[column] = [math.nan if v is None else v for v in switches[column]]
    lines = files["individuals_lines"]
    integers = {"parent_a": "Int64", "parent_b": "Int64", "substeps": "Int64"}  # empty cells: <NA>
    individuals = (pd.read_csv(io.StringIO("\n".join(lines) + "\n"), float_precision="round_trip", dtype=integers)
                   if lines else pd.DataFrame())
    if len(individuals):
        individuals["simulated"] = individuals["simulated"].astype(bool)
    genomes = {}
    for line in files["genome_lines"]:
        data = json.loads(line)
        genomes[data["genome"]] = Genome.from_dict(data)
    return Run(os.fspath(path), config, log, pd.DataFrame(events), switches, best, best_genome, individuals, genomes)
