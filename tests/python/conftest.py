"""Fixtures of the Python module's tests (registered with CTest as python.bindings, examples/python/CMakeLists.txt).

The test runs them as `python3 -m pytest -q tests/python` with PYTHONPATH=<build>/python and sets
FREEMO_CLI (the command-line program, which some tests compare the module with), FREEMO_SOURCE_DIR and
FREEMO_TEST_OUT (a folder for the files they write).
"""
import os
import pathlib
import subprocess

import numpy as np
import pytest

import freemo

SOURCE = pathlib.Path(os.environ.get("FREEMO_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[2]))
SPEECH = SOURCE / "examples" / "bundled" / "speech.wav"
TEXTGRID = SOURCE / "examples" / "bundled" / "speech.TextGrid"
BUNDLED = SOURCE / "examples" / "bundled" / "freemo-small.freemo"


def _cli_path():
    cli = os.environ.get("FREEMO_CLI")
    if not cli or not os.access(cli, os.X_OK):
        raise RuntimeError("set FREEMO_CLI to the freemo program (<build>/bin/freemo); ctest's python.bindings does")
    return cli


@pytest.fixture(scope="session")
def cli():
    """Runs `freemo ARGS...` and returns its standard output (fails the test on a nonzero status)."""
    path = _cli_path()

    def run(*args):
        done = subprocess.run([path, *map(str, args)], capture_output=True, text=True)
        assert done.returncode == 0, f"freemo {' '.join(map(str, args))}: {done.stderr}"
        return done.stdout

    return run


@pytest.fixture(scope="session")
def out_dir(tmp_path_factory):
    base = os.environ.get("FREEMO_TEST_OUT")
    if base:
        d = pathlib.Path(base) / "pytest"
        d.mkdir(parents=True, exist_ok=True)
        return d
    return tmp_path_factory.mktemp("freemo")


@pytest.fixture(scope="session")
def model():
    return freemo.load_model(BUNDLED)


@pytest.fixture(scope="session")
def speech():
    """The bundled clip as float32 samples at 16 kHz (its own rate)."""
    return freemo.read_audio(SPEECH)


def capsule_owned(a):
    """True when `a` is a view of a buffer the module handed over (no copy into numpy's own memory)."""
    return isinstance(a, np.ndarray) and not a.flags.owndata and type(a.base).__name__ == "PyCapsule"
