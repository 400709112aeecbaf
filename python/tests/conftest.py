"""Fixtures of the Python tests: the shipped robot's bundle and the softgait-evolve program, both
from the build (ctest passes them: tests/python in python/CMakeLists.txt)."""
import json
import os
import subprocess

import pytest

import softgait


def _env(name):
    value = os.environ.get(name)
    if not value:
        pytest.fail(f"{name} is not set (run the Python tests through ctest)")
    return value


@pytest.fixture(scope="session")
def bundle_path():
    return _env("SOFTGAIT_QUADRUPED_BUNDLE")


@pytest.fixture(scope="session")
def bundle(bundle_path):
    return softgait.Bundle(bundle_path)


@pytest.fixture(scope="session")
def evolve():
    """Run softgait-evolve with arguments; returns the completed process (never raises)."""
    return _program("SOFTGAIT_EVOLVE")


@pytest.fixture(scope="session")
def author():
    """Run softgait-author with arguments; returns the completed process (never raises)."""
    return _program("SOFTGAIT_AUTHOR")


def _program(variable):
    program = _env(variable)

    def run(*args):
        return subprocess.run([program, *map(str, args)], capture_output=True, text=True, check=False)

    return run


@pytest.fixture(scope="session")
def cli_eval(evolve, bundle_path):
    """`softgait-evolve eval ... --json` as a dict."""

    def run(*args):
        p = evolve("eval", bundle_path, "--json", *args)
        assert p.returncode == 0, p.stderr
        return json.loads(p.stdout)

    return run
