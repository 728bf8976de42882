"""The filter called sample by sample: against a closed-form truth, its refusals, and
the same inputs through `replay` giving the same numbers bit for bit."""

import math

import numpy as np
import pytest

import mekf

W = np.array([0.0, -0.0011, 0.0005])  # body rate, rad/s
BIAS = np.array([2e-4, -1e-4, 5e-5])  # gyro bias, rad/s
STEP_US = 50_000  # 20 Hz


def truth(t_s):
    """The attitude after turning at W for t_s from the identity (ECI → body, scalar
    last): a body-axis rotation by the angle |W| t."""
    phi = W * t_s
    a = np.linalg.norm(phi)
    s = math.sin(0.5 * a) / a if a > 1e-12 else 0.5
    return np.array([*(phi * s), math.cos(0.5 * a)])


def angle(a, b):
    """Angle between two attitudes, rad: 2 asin |vec(a ⊗ b⁻¹)|."""
    a = np.asarray(a, float)
    b = np.asarray(b, float) * np.array([-1, -1, -1, 1])
    v = a[3] * b[:3] + b[3] * a[:3] + np.cross(a[:3], b[:3])
    return 2 * math.asin(min(1.0, np.linalg.norm(v)))


def recording(seconds):
    """Gyro samples at 20 Hz and an exact star solution each second."""
    n = seconds * 20
    gyro = np.zeros(n, mekf.GYRO_DTYPE)
    gyro["t_us"] = np.arange(1, n + 1) * STEP_US
    gyro["rate"] = W + BIAS
    stars = np.zeros(seconds + 1, mekf.STAR_DTYPE)
    stars["t_us"] = np.arange(seconds + 1) * 1_000_000
    stars["tick_us"] = stars["t_us"] + np.where(stars["t_us"] == 0, STEP_US, 0)
    stars["q_eci_to_tracker"] = [truth(t * 1e-6) for t in stars["t_us"]]
    return gyro, stars


def test_converges_on_the_closed_form_truth():
    gyro, stars = recording(300)
    f = mekf.Mekf(mekf.Config.thesis())
    f.init_from_star(stars[0]["q_eci_to_tracker"], 0)
    fused = 0
    k = 1
    for g in gyro:
        f.propagate(g["rate"], g["t_us"])
        if g["t_us"] % 1_000_000 == 0:
            rep = f.update(stars=stars[k : k + 1])
            fused += int(rep["outcome"][0] == mekf.FUSED)
            k += 1
    e = f.estimate()
    err = angle(e["q_eci_to_body"], truth(300.0))
    assert fused == 300
    assert e["t_us"] == 300_000_000
    # The estimate's error against its own 1σ, and the bias found.
    assert err < 3 * np.linalg.norm(e["sigma"][:3])
    assert np.all(np.abs(e["gyro_bias_rad_s"] - BIAS) < 3 * e["sigma"][3:])
    assert np.abs(e["rate_rad_s"] - W).max() < 1e-5
    p = f.covariance()
    assert p.shape == (6, 6) and np.allclose(p, p.T)
    assert np.array_equal(np.sqrt(np.diag(p)), e["sigma"])
    h = f.health()
    assert h["star"]["fused"] == 300 and h["propagations"] == 6000


def test_sample_by_sample_equals_replay_bit_for_bit():
    gyro, stars = recording(60)
    est, rep = mekf.replay(gyro, stars, config=mekf.Config.thesis())
    f = mekf.Mekf(mekf.Config.thesis())
    f.init_from_star(stars[0]["q_eci_to_tracker"], 0)
    rows = [f.estimate()]  # the tick of the start, 50 000 µs
    k = 1
    for g in gyro[1:]:
        f.propagate(g["rate"], g["t_us"])
        if k < len(stars) and stars[k]["tick_us"] == g["t_us"]:
            f.update(stars=stars[k : k + 1])
            k += 1
        rows.append(f.estimate())
    assert len(rows) == len(est)
    for field in ("q_eci_to_body", "gyro_bias_rad_s", "sigma"):
        one = np.stack([r[field] for r in rows])
        assert np.array_equal(one.view(np.uint32), est[field].view(np.uint32)), field
    assert rep["outcome"][0] == mekf.STARTED
    assert np.all(rep["outcome"][1:] == mekf.FUSED)


def test_refusals_raise_with_their_cause_and_leave_the_filter_as_it_was():
    f = mekf.Mekf(mekf.Config.thesis())
    with pytest.raises(mekf.FilterError) as e:
        f.propagate([0.0, 0.0, 0.0], 50_000)
    assert e.value.code == "NotInitialised"
    f.init(truth(0.0), [0, 0, 0], 0)
    before = f.estimate()
    for rate, code in [([math.nan, 0, 0], "NonFinite"), ([0, 0, 10.0], "RateOutOfRange")]:
        with pytest.raises(mekf.FilterError) as e:
            f.propagate(rate, 50_000)
        assert e.value.code == code
    with pytest.raises(mekf.FilterError) as e:
        f.propagate([0, 0, 0], 0)
    assert e.value.code == "BadTimeStep"
    after = f.estimate()
    assert after.tobytes() == before.tobytes()
    assert f.health()["refused_samples"] == 3


def test_a_measurement_for_an_empty_slot_is_reported_invalid():
    f = mekf.Mekf(mekf.Config.thesis())
    f.init(truth(0.0), [0, 0, 0], 0)
    v = np.zeros(2, mekf.VECTOR_DTYPE)
    v["slot"] = [3, 0]
    v["dir_sensor"] = [0.0, 0.0, 1.0]
    v["ref_eci"] = [0.0, 0.0, 1.0]
    rep = f.update(vectors=v)
    assert rep["outcome"][0] == mekf.INVALID and rep["error"][0] == "UnknownSensor"
    assert rep["sensor"][0] == 4 and rep["sensor"][1] == 1
    assert rep["outcome"][1] in (mekf.FUSED, mekf.GATED)
    with pytest.raises(ValueError):
        f.update(vectors=np.zeros(mekf.MAX_SET + 1, mekf.VECTOR_DTYPE))


def test_replay_refuses_unsorted_and_untyped_arrays():
    gyro, stars = recording(5)
    gyro["t_us"][[3, 4]] = gyro["t_us"][[4, 3]]
    with pytest.raises(ValueError, match="gyro: row 4"):
        mekf.replay(gyro, stars, config=mekf.Config.thesis())
    with pytest.raises(TypeError):
        mekf.replay(np.zeros((10, 4)), config=mekf.Config.thesis())


def test_packed_and_misaligned_inputs_are_copied_or_refused():
    f = mekf.Mekf(mekf.Config.thesis())
    f.init(truth(0.0), [0, 0, 0], 0)
    # A user's packed dtype (fields at odd offsets), one row: copied into place.
    packed = np.dtype([("t_us", "<u8"), ("slot", "u1"), ("dir_sensor", "<f4", (3,)), ("ref_eci", "<f4", (3,)), ("sigma_rad", "<f4")])
    v = np.zeros(1, packed)
    v["dir_sensor"] = v["ref_eci"] = [0.0, 0.0, 1.0]
    assert f.update(vectors=v)["outcome"][0] in (mekf.FUSED, mekf.GATED)
    # The extension module itself refuses a misaligned array rather than reading it.
    raw = np.zeros(4 * 3 + 1, np.uint8)[1:].view(np.float32).reshape(1, 3)
    cols = {"t_us": np.zeros(1, np.uint64), "slot": np.zeros(1, np.uint8), "dir_sensor": raw, "ref_eci": raw.copy(), "sigma_rad": np.zeros(1, np.float32)}
    none = {"t_us": np.zeros(0, np.uint64), "q_eci_to_tracker": np.zeros((0, 4), np.float32)}
    with pytest.raises(ValueError, match="not aligned"):
        f._f.update(cols, none)
