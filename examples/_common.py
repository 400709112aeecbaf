"""What the examples share: where the shipped robot's bundle and softgait-evolve are."""
import os
import shutil

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def default_bundle():
    """The bundle tools/demo.sh writes (out/quadruped.bundle), else the test suite's."""
    for path in (os.path.join(ROOT, "out", "quadruped.bundle"), os.path.join(ROOT, "build", "quadruped.bundle")):
        if os.path.isdir(path):
            return path
    raise SystemExit("no bundle found: pass --bundle (softgait-author build assets/quadruped/quadruped.spec.json "
                     "-o robot.bundle makes one)")


def evolve_program():
    """softgait-evolve: the build's, else the one on PATH."""
    built = os.path.join(ROOT, "build", "evolver", "softgait-evolve")
    if os.access(built, os.X_OK):
        return built
    found = shutil.which("softgait-evolve")
    if not found:
        raise SystemExit("softgait-evolve not found: pass --evolve PATH")
    return found
