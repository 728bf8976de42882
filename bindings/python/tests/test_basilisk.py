"""The filter flying inside Basilisk (examples/basilisk_mekf.py): Basilisk's spacecraft,
orbit, field and sensor models, `mekf.basilisk.MekfNav` in the loop, scored against
Basilisk's truth.

Statistics over RUNS seeds of 20 min each, scored from 300 s (after the gyro bias has
settled):
- star tracker alone: the RMS error pooled over the three axes and the runs within 5 %
  of the single-axis Riccati floor for the figures flown (one 20-min run scatters by
  about 1.5 % (1σ), so the mean of four by about 0.8 %);
- the mean NEES within 0.15 of 3 (one run scatters by about 0.05, four by 0.025);
- all sensors (star tracker, six coarse sun sensors, magnetometer) on the same seeds no
  worse than the star tracker alone.

Skipped when Basilisk (`pip install bsk`) is not installed, unless
MEKF_REQUIRE_BASILISK is set.
"""

import math
import os
import pathlib
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

if not os.environ.get("MEKF_REQUIRE_BASILISK"):
    pytest.importorskip("Basilisk")

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "examples"))
import basilisk_mekf as bm  # noqa: E402

RUNS = 4
DURATION_S, FROM_S = 1200.0, 300.0
STAR, ALL = ("star",), ("star", "sun", "mag")
DEG = math.pi / 180


def _fly(args):
    sensors, seed = args
    return bm.fly(sensors, seed, DURATION_S, FROM_S)


@pytest.fixture(scope="module")
def flights():
    jobs = [(s, seed) for s in (STAR, ALL) for seed in range(1, RUNS + 1)]
    with ProcessPoolExecutor(max_workers=2) as pool:
        done = list(pool.map(_fly, jobs))
    out = {STAR: done[:RUNS], ALL: done[RUNS:]}
    for name, fl in out.items():
        for seed, f in enumerate(fl, 1):
            print(f"{'+'.join(name)} seed {seed}: RMS x/y/z {f.rms_rad() / DEG} deg, mean NEES {f.nees.mean():.3f}")
    return out


def pooled_rms(fl):
    return math.sqrt(np.mean([np.mean(f.error_rad**2) for f in fl]))


def test_riccati_floor_is_the_repositorys_figure():
    # docs/simulator-defaults.md: thesis-1's sensors (1 Hz tracker at 1.131e-4 rad,
    # ARW 0.028 °/√s, 20 Hz) give a time-averaged floor of about 0.0204° per axis.
    floor = bm.riccati_floor_rad(0.028 * DEG, 0.00018 * DEG, 1.131e-4, 20.0, 1.0)
    assert floor / DEG == pytest.approx(0.0204, abs=0.00005)


def test_star_tracker_alone_sits_on_the_riccati_floor(flights):
    floor = bm.floor_for(bm.FIGURES)
    fl = flights[STAR]
    ratio = pooled_rms(fl) / floor
    own = math.sqrt(np.mean([np.mean(f.sigma_rad**2) for f in fl])) / floor
    print(f"star tracker alone: pooled RMS / floor {ratio:.4f}, the filter's own 1σ / floor {own:.4f}, floor {floor / DEG:.5f} deg")
    assert abs(ratio - 1.0) < 0.05
    # The three-axis f32 filter's own steady-state 1σ is the single-axis analysis's.
    assert abs(own - 1.0) < 0.01


@pytest.mark.parametrize("sensors", [STAR, ALL], ids=["star", "all"])
def test_mean_nees_is_three(flights, sensors):
    fl = flights[sensors]
    nees = float(np.mean([f.nees.mean() for f in fl]))
    inside = np.mean(np.concatenate([np.abs(f.error_rad) <= 3 * f.sigma_rad for f in fl]), axis=0)
    print(f"{'+'.join(sensors)}: mean NEES {nees:.3f} over {RUNS} runs; within 3σ per axis {100 * inside} %")
    assert abs(nees - 3.0) < 0.15
    assert np.all(inside >= 0.99)


def test_all_sensors_are_no_worse_than_the_star_tracker_alone(flights):
    star, everything = pooled_rms(flights[STAR]), pooled_rms(flights[ALL])
    print(f"pooled RMS: star tracker alone {star / DEG:.5f} deg, all sensors {everything / DEG:.5f} deg")
    assert everything <= star
    assert not any(f.refused for f in flights[ALL] + flights[STAR])
