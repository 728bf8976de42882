"""A run recorded by the simulator, replayed from Python: the Python path (arrays into
`mekf.replay`, the bindings' own loop over ekf-core) equals the Rust path (`host-sim
replay`, the simulator's loop) bit for bit."""

import json

import numpy as np
import pytest

import mekf

# thesis-4 (ideal sensors, 2 min) and realistic (every imperfection of
# host-sim/README.md, 5 min: gated sun readings, late replies, a field model error).
RUNS = [("thesis-4", 120), ("realistic", 300)]


@pytest.fixture(scope="module", params=RUNS, ids=[r[0] for r in RUNS])
def recorded(request, host_sim, tmp_path_factory):
    scenario, seconds = request.param
    out = tmp_path_factory.mktemp(scenario)
    host_sim("run", "--scenario", scenario, "--seed", 7, "--duration", seconds, "--out", out / "run", "--force")
    host_sim("replay", "--scenario", scenario, "--measurements", out / "run" / "measurements.csv", "--out", out / "replay", "--force")
    return scenario, out


def bits(a):
    return np.ascontiguousarray(a).view(np.uint32)


def test_python_replay_equals_the_simulators_bit_for_bit(recorded):
    scenario, out = recorded
    path = out / "run" / "measurements.csv"
    rec = mekf.read_measurements(path, scenario)
    est, rep = mekf.replay(rec["gyro"], rec["stars"], rec["suns"], rec["mags"], config=mekf.Config.from_scenario(scenario))
    rust = mekf.replay_file(path, scenario)
    assert len(est) == len(rust) > 1000
    assert np.array_equal(est["tick_us"], rust["tick_us"])
    for field in ("q_eci_to_body", "gyro_bias_rad_s", "sigma"):
        assert np.array_equal(bits(est[field]), bits(rust[field])), field

    # The same run as `host-sim replay` wrote it: estimate.csv to its printed digits,
    # and replay.json's counts of fused and gated measurements per sensor.
    csv = np.genfromtxt(out / "replay" / "estimate.csv", delimiter=",", skip_header=2)
    assert csv.shape[0] == len(est)
    assert np.allclose(csv[:, 1:5], est["q_eci_to_body"], atol=1e-9, rtol=0)
    assert np.allclose(csv[:, 8:14], est["sigma"], rtol=1e-6, atol=0)
    counts = json.loads((out / "replay" / "replay.json").read_text())["counts"]
    for k, outcome in ((counts["fused"], mekf.FUSED), (counts["gated"], mekf.GATED)):
        mine = [int(np.sum((rep["sensor"] == s) & (rep["outcome"] == outcome))) for s in range(4)]
        assert mine == k, (outcome, mine, k)
    assert int(np.sum(rep["outcome"] == mekf.STARTED) > 0) == min(counts["inits"], 1)


def test_report_rows_are_the_measurements_offered(recorded):
    scenario, out = recorded
    rec = mekf.read_measurements(out / "run" / "measurements.csv", scenario)
    _, rep, counts = mekf.replay(**rec, config=mekf.Config.from_scenario(scenario), return_counts=True)
    assert len(rep) == len(rec["stars"]) + len(rec["suns"]) + len(rec["mags"])
    fused = rep[rep["outcome"] == mekf.FUSED]
    # A fused measurement passed its gate; its innovation variance is positive.
    assert np.all(fused["test_ratio"] <= 1.0)
    assert np.all(fused["innov_var"][:, :2] > 0)
    h = counts["health"]
    assert h["star"]["fused"] == int(np.sum(fused["sensor"] == mekf.SENSOR_STAR))
    assert counts["gyro_refused"] == 0
