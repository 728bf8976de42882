"""The configuration: dicts in datasheet units, the simulator's scenarios, and every
refusal naming its key."""

import copy

import pytest

import mekf


def test_thesis_dict_round_trips_and_reads_as_the_datasheet():
    d = mekf.Config.thesis().to_dict()
    # The thesis's ADIS16405 figures (docs/simulator-defaults.md) as written there.
    assert d["gyro"]["arw_deg_sqrt_s"] == 0.028
    assert d["gyro"]["rrw_deg_s_sqrt_s"] == 0.00018
    assert d["star_tracker"]["arcsec_3sigma"] == [70.0, 70.0, 70.0]
    assert mekf.Config(d).to_dict() == d


def test_si_figures_follow_the_datasheet_units():
    c = mekf.Config.thesis()
    arw, _ = c.gyro_noise_si
    # 0.028 °/√s in rad/√s, and 70 arcsec 3σ as 1σ in rad.
    assert arw == pytest.approx(0.028 * 3.141592653589793 / 180, rel=1e-6)
    assert c.star_sigma_rad[0] == pytest.approx(70 / 3 / 3600 * 3.141592653589793 / 180, rel=1e-6)
    assert c.gyro_period_s == pytest.approx(0.05)


def test_scenario_config_is_the_one_the_simulator_flies():
    d = mekf.Config.from_scenario("thesis-4").to_dict()
    assert d["gyro"]["range_deg_s"] == 75.0
    sun = d["vector_sensors"][0]
    assert sun["correlated_deg_rms"] == 0.1 and sun["correlated_tau_s"] == 300.0
    assert d["vector_sensors"][2]["field_noise"] == pytest.approx(1.25e-7)
    assert d["vector_sensors"][3] is None


def test_scenario_toml_file_is_read_as_the_simulator_reads_it(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text('name = "mine"\n[gyro]\narw_deg_sqrt_s = 0.05\n[star_tracker]\naccuracy_arcsec_3sigma = 30.0\n')
    d = mekf.Config.from_scenario(str(f)).to_dict()
    assert d["gyro"]["arw_deg_sqrt_s"] == 0.05
    assert d["star_tracker"]["arcsec_3sigma"][:2] == [30.0, 30.0]


@pytest.mark.parametrize(
    "text",
    ['[gyro]\narw_deg_sqrt_z = 1.0\n', '[gyro]\narw_deg_sqrt_s = "fast"\n', "[gyro]\narw_deg_sqrt_s = -1.0\n"],
)
def test_a_bad_scenario_file_is_refused_with_its_key(tmp_path, text):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(mekf.ConfigError) as e:
        mekf.Config.from_scenario(str(f))
    assert "arw_deg_sqrt" in str(e.value)


def test_an_unknown_scenario_names_the_built_in_ones():
    with pytest.raises(mekf.ConfigError) as e:
        mekf.Config.from_scenario("thesis-9")
    assert "thesis-4" in str(e.value)


def _thesis():
    return mekf.Config.thesis().to_dict()


def _set(d, path, value):
    keys = path.replace("]", "").replace("[", ".").split(".")
    node = d
    for k in keys[:-1]:
        node = node[int(k)] if k.isdigit() else node[k]
    node[keys[-1]] = value


@pytest.mark.parametrize(
    "path,value,field",
    [
        ("gyro.arw_deg_sqrt_s", -1.0, "gyro.arw_deg_sqrt_s"),
        ("gyro.arw_deg_sqrt_s", "fast", "gyro.arw_deg_sqrt_s"),
        ("gyro.rate_hz", 0.0, "gyro.range_deg_s"),
        ("star_tracker.arcsec_3sigma", [70.0, 0.0, 70.0], "star_tracker.arcsec_3sigma"),
        ("star_tracker.arcsec_3sigma", [70.0, 70.0], "star_tracker.arcsec_3sigma"),
        ("star_tracker.dcm_body_to_tracker", [[2, 0, 0], [0, 1, 0], [0, 0, 1]], "star_tracker.dcm_body_to_tracker"),
        ("vector_sensors[0].noise_deg_rms", float("nan"), "vector_sensors[0].noise_deg_rms"),
        ("vector_sensors[1].dcm_body_to_sensor", [[1, 0, 0], [0, 1, 0], [0, 0, -1]], "vector_sensors[1].dcm_body_to_sensor"),
        ("vector_sensors[2].field_noise", -1e-7, "vector_sensors[2].field_noise"),
        ("gate_probability", 1.5, "gate_probability"),
        ("initial_attitude_deg", 0.0, "initial_attitude_deg"),
        ("max_latency_s", 30.0, "max_latency_s"),
    ],
)
def test_each_refusal_names_its_key(path, value, field):
    d = _thesis()
    _set(d, path, value)
    with pytest.raises(mekf.ConfigError) as e:
        mekf.Config(d)
    assert e.value.field == field, str(e.value)
    assert isinstance(e.value, ValueError)


def test_unknown_and_missing_keys_are_named():
    d = _thesis()
    d["gyro"]["arw_deg_per_s"] = 1.0
    with pytest.raises(mekf.ConfigError) as e:
        mekf.Config(d)
    assert e.value.field == "gyro.arw_deg_per_s"
    d = _thesis()
    del d["gyro"]["rate_hz"]
    with pytest.raises(mekf.ConfigError) as e:
        mekf.Config(d)
    assert e.value.field == "gyro.rate_hz" and "missing" in str(e.value)
    d = _thesis()
    d["vector_sensors"] = [None] * 5
    with pytest.raises(mekf.ConfigError) as e:
        mekf.Config(d)
    assert e.value.field == "vector_sensors"


def test_datasheet_hour_units_are_taken_and_converted():
    d = _thesis()
    g = d["gyro"]
    del g["arw_deg_sqrt_s"]
    g["arw_deg_sqrt_h"] = 0.028 * 60.0
    c = mekf.Config(copy.deepcopy(d))
    assert c.gyro_noise_si[0] == pytest.approx(mekf.Config.thesis().gyro_noise_si[0], rel=1e-6)
