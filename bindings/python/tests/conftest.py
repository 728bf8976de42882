"""Shared fixtures: the simulator's command line, to record runs."""

import os
import pathlib
import shlex
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def host_sim():
    """A function running ``host-sim`` with arguments: the binary named by
    ``MEKF_HOST_SIM`` (e.g. target/debug/host-sim, the test build), else ``cargo run`` in the
    repository."""
    cmd = os.environ.get("MEKF_HOST_SIM")
    base = shlex.split(cmd) if cmd else ["cargo", "run", "-q", "--release", "-p", "host-sim", "--"]

    def run(*args):
        done = subprocess.run(base + [str(a) for a in args], cwd=REPO, capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        return done.stdout

    return run
