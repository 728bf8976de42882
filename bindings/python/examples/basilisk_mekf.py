"""The MEKF flying in Basilisk: Basilisk's own spacecraft, orbit, field and sensor models
(IMU, star tracker, six coarse sun sensors, magnetometer) with ``mekf.basilisk.MekfNav``
in the loop, and the error against Basilisk's truth with the filter's own 3σ.

    python bindings/python/examples/basilisk_mekf.py --sensors star --minutes 30 --plot out.png

``fly()`` is what the tests call (bindings/python/tests/test_basilisk.py). The sensor
figures are ``FIGURES`` below: each Basilisk noise model set to white noise of the
stated 1σ, and the filter configured with the same figures in datasheet units.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np
from Basilisk.architecture import messaging
from Basilisk.simulation import (
    coarseSunSensor,
    imuSensor,
    magneticFieldCenteredDipole,
    magnetometer,
    spacecraft,
    starTracker,
)
from Basilisk.utilities import (
    SimulationBaseClass,
    macros,
    orbitalMotion,
    simIncludeGravBody,
    simSetPlanetEnvironment,
)

import mekf
from mekf.basilisk import CssArray, MekfNav, mrp_to_q

DEG = math.pi / 180.0


@dataclass
class Figures:
    """The sensors' figures (each a white-noise 1σ) and the task rates."""

    gyro_hz: float = 20.0
    #: Gyro angle random walk, °/√s (the thesis's ADIS16405): per-sample rate noise
    #: is this over √(sample interval).
    gyro_arw_deg_sqrt_s: float = 0.028
    #: Assumed by the filter only (Basilisk's gyro bias here is a constant), °/s/√s.
    gyro_rrw_deg_s_sqrt_s: float = 0.00018
    gyro_bias_deg_s: tuple = (0.05, -0.03, 0.02)
    star_hz: float = 1.0
    #: 70 arcsec 3σ per axis (the thesis's star tracker).
    star_arcsec_3sigma: float = 70.0
    css_noise: float = 0.01
    mag_noise_t: float = 1.25e-7


FIGURES = Figures()
CUBE_NORMALS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
SUN_SLOT, MAG_SLOT = 0, 1


def filter_config(fig: Figures) -> mekf.Config:
    """The filter's configuration: the same figures, in the filter's datasheet units."""
    sun_sigma_deg = math.sqrt(2.0) * fig.css_noise / DEG
    return mekf.Config(
        {
            "gyro": {
                "arw_deg_sqrt_s": fig.gyro_arw_deg_sqrt_s,
                "rrw_deg_s_sqrt_s": fig.gyro_rrw_deg_s_sqrt_s,
                "initial_bias_deg_s": 0.1,
                "range_deg_s": 300.0,
                "rate_hz": fig.gyro_hz,
            },
            "star_tracker": {"arcsec_3sigma": [fig.star_arcsec_3sigma] * 3},
            "vector_sensors": [
                {"noise_deg_rms": sun_sigma_deg},
                {"field_noise": fig.mag_noise_t, "field_magnitude": 30e-6},
            ],
            "initial_attitude_deg": 5.0,
        }
    )


@dataclass
class Flight:
    """One flight: times (s), body-axis attitude error (rad), the filter's 1σ (rad)
    and NEES, from ``metrics_from_s`` on."""

    t_s: np.ndarray
    error_rad: np.ndarray
    sigma_rad: np.ndarray
    nees: np.ndarray
    refused: dict = field(default_factory=dict)

    def rms_rad(self) -> np.ndarray:
        return np.sqrt(np.mean(self.error_rad**2, axis=0))


def _error(q_est: np.ndarray, q_true: np.ndarray) -> np.ndarray:
    """Small-angle error 2·vec(q_est ⊗ q_true⁻¹), body axes (rows of quaternions)."""
    b = q_true * np.array([-1, -1, -1, 1])
    a = q_est
    v = a[:, 3:4] * b[:, :3] + b[:, 3:4] * a[:, :3] + np.cross(a[:, :3], b[:, :3])
    w = a[:, 3] * b[:, 3] - np.sum(a[:, :3] * b[:, :3], axis=1)
    return 2.0 * v * np.sign(w)[:, None]


def _orbit(sc_object, mu: float) -> None:
    oe = orbitalMotion.ClassicElements()
    oe.a, oe.e, oe.i = 6878.137e3, 0.0001, 97.4 * DEG
    oe.Omega, oe.omega, oe.f = 40.0 * DEG, 0.0, 10.0 * DEG
    r, v = orbitalMotion.elem2rv(mu, oe)
    sc_object.hub.r_CN_NInit = r
    sc_object.hub.v_CN_NInit = v


def fly(sensors=("star",), seed: int = 1, duration_s: float = 1800.0, metrics_from_s: float = 60.0, fig: Figures = FIGURES) -> Flight:
    """Fly ``duration_s`` with the sensors named (``star``, ``sun``, ``mag``; the gyro
    always) and Basilisk's noise streams seeded from ``seed``."""
    sim = SimulationBaseClass.SimBaseClass()
    proc = sim.CreateNewProcess("dynamics")
    step_ns = macros.sec2nano(1.0 / fig.gyro_hz)
    # At each time the dynamics run first, then the star tracker, then the gyro rate's
    # sensors and the filter: a star solution is fused on the tick of its image.
    proc.addTask(sim.CreateNewTask("dynamics", step_ns), 300)
    proc.addTask(sim.CreateNewTask("star", macros.sec2nano(1.0 / fig.star_hz)), 200)
    proc.addTask(sim.CreateNewTask("fast", step_ns), 100)

    sc = spacecraft.Spacecraft()
    sc.ModelTag = "cubesat"
    sc.hub.mHub = 4.0
    sc.hub.IHubPntBc_B = [[0.035, 0.0, 0.0], [0.0, 0.037, 0.0], [0.0, 0.0, 0.008]]
    sc.hub.sigma_BNInit = [[0.1], [-0.2], [0.3]]
    sc.hub.omega_BN_BInit = [[0.0012], [-0.0011], [0.0005]]
    grav = simIncludeGravBody.gravBodyFactory()
    earth = grav.createEarth()
    earth.isCentralBody = True
    grav.addBodiesTo(sc)
    _orbit(sc, earth.mu)
    sim.AddModelToTask("dynamics", sc)

    rng = np.random.default_rng(seed)
    seeds = iter(int(s) for s in rng.integers(1, 2**31 - 1, size=16))

    imu = imuSensor.ImuSensor()
    imu.ModelTag = "imu"
    imu.scStateInMsg.subscribeTo(sc.scStateOutMsg)
    rate_sigma = fig.gyro_arw_deg_sqrt_s * DEG * math.sqrt(fig.gyro_hz)
    imu.PMatrixGyro = np.eye(3) * rate_sigma
    imu.setAMatrixGyro(np.zeros((3, 3)))
    imu.senRotBias = [b * DEG for b in fig.gyro_bias_deg_s]
    imu.RNGSeed = next(seeds)
    sim.AddModelToTask("fast", imu, 200)

    config = filter_config(fig)
    nav = MekfNav(config, css=CssArray(CUBE_NORMALS, fig.css_noise, SUN_SLOT), mag_slot=MAG_SLOT, mag_noise_t=fig.mag_noise_t)
    nav.imuInMsg.subscribeTo(imu.sensorOutMsg)
    keep = []  # Basilisk modules and messages must outlive the run

    if "star" in sensors:
        st = starTracker.StarTracker()
        st.ModelTag = "starTracker"
        st.scStateInMsg.subscribeTo(sc.scStateOutMsg)
        st.PMatrix = np.eye(3) * (fig.star_arcsec_3sigma / 3.0 / 3600.0 * DEG)
        st.setAMatrix(np.zeros((3, 3)))
        st.RNGSeed = next(seeds)
        sim.AddModelToTask("star", st, 200)
        nav.stInMsg.subscribeTo(st.sensorOutMsg)
        keep.append(st)
    if "sun" in sensors:
        sun = messaging.SpicePlanetStateMsgPayload()
        sun.PositionVector = list(orbitalMotion.AU * 1000.0 * np.array([0.6, 0.7, 0.38]) / np.linalg.norm([0.6, 0.7, 0.38]))
        sun_msg = messaging.SpicePlanetStateMsg().write(sun)
        css_list = []
        for n in CUBE_NORMALS:
            c = coarseSunSensor.CoarseSunSensor()
            c.fov, c.scaleFactor, c.minOutput, c.maxOutput = math.pi / 2, 1.0, -1.0, 2.0
            c.senNoiseStd = fig.css_noise
            c.setAMatrix(np.zeros((1, 1)))
            c.nHat_B = list(n)
            c.RNGSeed = next(seeds)
            c.sunInMsg.subscribeTo(sun_msg)
            c.stateInMsg.subscribeTo(sc.scStateOutMsg)
            css_list.append(c)
        array = coarseSunSensor.CSSConstellation()
        array.ModelTag = "css"
        array.sensorList = coarseSunSensor.CSSVector(css_list)
        sim.AddModelToTask("fast", array, 200)
        nav.cssInMsg.subscribeTo(array.constellationOutMsg)
        nav.sunInMsg.subscribeTo(sun_msg)
        nav.scStateInMsg.subscribeTo(sc.scStateOutMsg)
        keep += [sun_msg, css_list, array]
    if "mag" in sensors:
        field_model = magneticFieldCenteredDipole.MagneticFieldCenteredDipole()
        field_model.ModelTag = "dipole"
        simSetPlanetEnvironment.centeredDipoleMagField(field_model, "earth")
        field_model.addSpacecraftToModel(sc.scStateOutMsg)
        sim.AddModelToTask("fast", field_model, 250)
        tam = magnetometer.Magnetometer()
        tam.ModelTag = "tam"
        tam.stateInMsg.subscribeTo(sc.scStateOutMsg)
        tam.magInMsg.subscribeTo(field_model.envOutMsgs[0])
        tam.senNoiseStd = [fig.mag_noise_t] * 3
        tam.setAMatrix(np.zeros((3, 3)))
        tam.RNGSeed = next(seeds)
        sim.AddModelToTask("fast", tam, 200)
        nav.tamInMsg.subscribeTo(tam.tamDataOutMsg)
        nav.magFieldInMsg.subscribeTo(field_model.envOutMsgs[0])
        keep += [field_model, tam]

    sim.AddModelToTask("fast", nav, 10)
    truth = sc.scStateOutMsg.recorder(step_ns)
    sim.AddModelToTask("fast", truth, 5)
    sim.InitializeSimulation()
    sim.ConfigureStopTime(macros.sec2nano(duration_s))
    sim.ExecuteSimulation()
    return _score(nav, truth, metrics_from_s)


def _score(nav: MekfNav, truth, metrics_from_s: float) -> Flight:
    t_truth = np.asarray(truth.times())
    q_true = np.array([mrp_to_q(s) for s in np.asarray(truth.sigma_BN)])
    t_est = np.array([h[0] for h in nav.history])
    idx = np.searchsorted(t_truth, t_est)
    ok = (idx < len(t_truth)) & (t_truth[np.minimum(idx, len(t_truth) - 1)] == t_est)
    ok &= t_est >= macros.sec2nano(metrics_from_s)
    rows = [h for h, k in zip(nav.history, ok) if k]
    q_est = np.array([r[1] for r in rows], float)
    err = _error(q_est, q_true[idx[ok]])
    cov = np.array([r[3] for r in rows], float)
    nees = np.einsum("ni,nij,nj->n", err, np.linalg.inv(cov), err)
    sigma = np.array([r[2][:3] for r in rows], float)
    return Flight(t_est[ok] * 1e-9, err, sigma, nees, dict(nav.refused))


def riccati_floor_rad(arw_rad_sqrt_s: float, rrw_rad_s_sqrt_s: float, sigma_rad: float, gyro_hz: float, star_hz: float) -> float:
    """The single-axis steady-state attitude 1σ (rad), averaged over the gyro ticks of
    one star interval (the post-update tick and the propagated ones): the discrete
    Riccati equation of an angle and a gyro bias, iterated to convergence (f64)."""
    dt = 1.0 / gyro_hz
    n = int(round(gyro_hz / star_hz))
    phi = np.array([[1.0, -dt], [0.0, 1.0]])
    q = np.array(
        [
            [arw_rad_sqrt_s**2 * dt + rrw_rad_s_sqrt_s**2 * dt**3 / 3.0, -(rrw_rad_s_sqrt_s**2) * dt**2 / 2.0],
            [-(rrw_rad_s_sqrt_s**2) * dt**2 / 2.0, rrw_rad_s_sqrt_s**2 * dt],
        ]
    )
    p = np.diag([1e-4, 1e-8])
    # The bias settles with a time constant of hundreds of star intervals at these
    # figures; 20 000 intervals leave the angle's variance converged to machine precision.
    for _ in range(20000):
        for _ in range(n):
            p = phi @ p @ phi.T + q
        k = p[:, 0] / (p[0, 0] + sigma_rad**2)
        p = p - np.outer(k, p[0, :])
    samples = [p[0, 0]]
    for _ in range(n - 1):
        p = phi @ p @ phi.T + q
        samples.append(p[0, 0])
    return math.sqrt(float(np.mean(samples)))


def floor_for(fig: Figures) -> float:
    """The floor of ``riccati_floor_rad`` for the star tracker alone with ``fig``."""
    c = filter_config(fig)
    arw, rrw = c.gyro_noise_si
    return riccati_floor_rad(arw, rrw, c.star_sigma_rad[0], fig.gyro_hz, fig.star_hz)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sensors", default="star,sun,mag", help="comma-separated: star, sun, mag (the gyro always) [%(default)s]")
    ap.add_argument("--minutes", type=float, default=30.0, help="flight length [%(default)s]")
    ap.add_argument("--seed", type=int, default=1, help="seed of Basilisk's noise streams [%(default)s]")
    ap.add_argument("--plot", help="write the error and ±3σ per axis to this PNG (needs matplotlib)")
    a = ap.parse_args(argv)
    sensors = tuple(s.strip() for s in a.sensors.split(",") if s.strip())
    start = time.perf_counter()
    f = fly(sensors, a.seed, a.minutes * 60.0)
    took = time.perf_counter() - start
    floor = floor_for(FIGURES)
    rms = f.rms_rad() / DEG
    print(f"{'+'.join(sensors)}, seed {a.seed}, {a.minutes:g} min in {took:.1f} s")
    print("RMS error x / y / z, deg: " + " / ".join(f"{r:.5f}" for r in rms))
    print(f"single-axis Riccati floor (star tracker and gyro), deg: {floor / DEG:.5f}")
    print(f"mean NEES {np.mean(f.nees):.3f} (3 for a consistent filter); within 3σ per axis: "
          + " / ".join(f"{100 * np.mean(np.abs(f.error_rad[:, i]) <= 3 * f.sigma_rad[:, i]):.2f} %" for i in range(3)))
    if a.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(3, 1, sharex=True, figsize=(9, 7))
        for i, ax in enumerate(axes):
            ax.plot(f.t_s, f.error_rad[:, i] / DEG * 3600, lw=0.5, label="error")
            ax.plot(f.t_s, 3 * f.sigma_rad[:, i] / DEG * 3600, "r", lw=0.8, label="±3σ")
            ax.plot(f.t_s, -3 * f.sigma_rad[:, i] / DEG * 3600, "r", lw=0.8)
            ax.set_ylabel(f"{'xyz'[i]}, arcsec")
        axes[0].legend(loc="upper right")
        axes[0].set_title(f"MEKF in Basilisk ({'+'.join(sensors)}): attitude error and the filter's 3σ")
        axes[-1].set_xlabel("time, s")
        fig.tight_layout()
        fig.savefig(a.plot, dpi=110)
        print(f"wrote {a.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
