"""The MEKF as a Basilisk module (bindings/python/README.md, "Basilisk").

:class:`MekfNav` is a Python ``SysModel``: it reads Basilisk's sensor output messages —
the IMU (``IMUSensorMsg``), the star tracker (``STSensorMsg``), a coarse-sun-sensor
array (``CSSArraySensorMsg``) and a three-axis magnetometer (``TAMSensorMsg``) — and
writes the filter's estimate as a ``NavAttMsg``. Put it in the same task as the IMU, at
a lower priority, so that it reads the sample the IMU wrote on that tick.

The on-board reference directions come from messages as well: the Sun's ephemeris
(``SpicePlanetStateMsg``) with the spacecraft's position (``SCStatesMsg``, of which
only ``r_BN_N`` is read: in flight it is the GPS fix), and the field model's
``MagneticFieldMsg`` at the spacecraft. The module never reads the attitude.

Conventions: Basilisk's inertial frame N is the filter's ECI; Basilisk's Euler
parameters (scalar first) and the filter's quaternion (scalar last) describe the same
[BN] matrix, so the conversion is a reordering.
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np
from Basilisk.architecture import messaging, sysModel

from . import Config, Mekf

def ep_to_q(beta: Sequence[float]) -> np.ndarray:
    """Basilisk Euler parameters (β0 scalar first) → the filter's quaternion."""
    b = np.asarray(beta, float)
    return np.array([b[1], b[2], b[3], b[0]])


def q_to_mrp(q: Sequence[float]) -> np.ndarray:
    """Scalar-last quaternion → the MRP of the same rotation (the short one)."""
    q = np.asarray(q, float)
    if q[3] < 0:
        q = -q
    return q[:3] / (1.0 + q[3])


def mrp_to_q(sigma: Sequence[float]) -> np.ndarray:
    """MRP → scalar-last quaternion."""
    s = np.asarray(sigma, float)
    s2 = s @ s
    return np.array([*(2 * s / (1 + s2)), (1 - s2) / (1 + s2)])


class CssArray:
    """A coarse-sun-sensor array read as one direction: ``normals_B`` (n×3) opposite in
    pairs (+x, −x, +y, −y, +z, −z for the faces of a cube), every sensor with a 90° field
    of view, scale 1 and readings that may go below zero (a dark face reads its noise).
    Then the Sun's body-frame direction is the difference of each pair's cosines,
    unbiased, with per-axis noise √2·σ; its direction error is that over its length,
    rad, per axis across the line of sight."""

    def __init__(self, normals_B: np.ndarray, noise_std: float, slot: int) -> None:
        self.normals_B = np.asarray(normals_B, float)
        n = len(self.normals_B)
        if n % 2 or not np.allclose(self.normals_B[0::2], -self.normals_B[1::2]):
            raise ValueError("normals_B: sensors must come in opposite pairs (+a, −a, …)")
        self.axes = self.normals_B[0::2]
        if np.linalg.matrix_rank(self.axes) < 3:
            raise ValueError("normals_B: the pairs' axes must span three dimensions")
        # The least-squares solution of axes · s = (pair differences).
        self._solve = np.linalg.pinv(self.axes)
        self.noise_std = float(noise_std)
        self.slot = int(slot)

    def direction(self, cos_values: Sequence[float]) -> tuple[np.ndarray, float]:
        """The body-frame Sun vector of one reading and its direction 1σ, rad."""
        c = np.asarray(cos_values, float)[: len(self.normals_B)]
        along = c[0::2] - c[1::2]
        s = self._solve @ along
        length = float(np.linalg.norm(s))
        return s, np.sqrt(2.0) * self.noise_std / max(length, 1e-9)


class MekfNav(sysModel.SysModel):
    """The MEKF in a Basilisk simulation.

    ``config`` is a :class:`mekf.Config` whose gyro rate is the task's rate. ``css``
    (a :class:`CssArray`) and ``mag_slot`` say which configured vector-sensor slots the
    sun-sensor array and the magnetometer are; ``mag_noise_t`` the magnetometer's noise
    per axis, T (each measurement's σ is that over the reference field's magnitude).
    Link the input messages you fly (``imuInMsg`` is required; a sensor whose message
    is not linked is not used), and ``sunInMsg`` + ``scStateInMsg`` for the sun array,
    ``magFieldInMsg`` for the magnetometer.

    Every tick it records ``history`` rows: time (ns), attitude, 1σ and the body-axis
    attitude covariance (3×3), for analysis.
    """

    def __init__(
        self,
        config: Config,
        css: Optional[CssArray] = None,
        mag_slot: Optional[int] = None,
        mag_noise_t: float = 0.0,
    ) -> None:
        super().__init__()
        self.ModelTag = "mekfNav"
        self.filter = Mekf(config)
        self.css = css
        self.mag_slot = mag_slot
        self.mag_noise_t = float(mag_noise_t)
        self.imuInMsg = messaging.IMUSensorMsgReader()
        self.stInMsg = messaging.STSensorMsgReader()
        self.cssInMsg = messaging.CSSArraySensorMsgReader()
        self.tamInMsg = messaging.TAMSensorMsgReader()
        self.sunInMsg = messaging.SpicePlanetStateMsgReader()
        self.scStateInMsg = messaging.SCStatesMsgReader()
        self.magFieldInMsg = messaging.MagneticFieldMsgReader()
        self.attOutMsg = messaging.NavAttMsg()
        self.history: list = []
        self.refused: dict = {}
        self._last_star_ns = -1
        self.updates = 0
        self._sun_B = np.zeros(3)

    def Reset(self, CurrentSimNanos: int) -> None:  # noqa: N802 (Basilisk's name)
        if not self.imuInMsg.isLinked():
            raise RuntimeError("mekfNav.imuInMsg is not linked")
        self.history = []

    # -- the measurements of this tick, as the columns the extension module takes ------

    def _star(self, t_us: int) -> dict:
        if self.stInMsg.isLinked() and self.stInMsg.isWritten():
            st = self.stInMsg()
            if st.timeTag != self._last_star_ns:
                self._last_star_ns = st.timeTag
                return {
                    "t_us": np.array([st.timeTag // 1000], np.uint64),
                    "q_eci_to_tracker": ep_to_q(st.qInrtl2Case).astype(np.float32).reshape(1, 4),
                }
        return _NO_STARS

    def _vectors(self, t_us: int) -> dict:
        rows = []
        if self.css is not None and self.cssInMsg.isLinked() and self.cssInMsg.isWritten():
            s_B, sigma = self.css.direction(self.cssInMsg().CosValue)
            r_sun = np.asarray(self.sunInMsg().PositionVector) - np.asarray(self.scStateInMsg().r_BN_N)
            if np.linalg.norm(s_B) > 0.5:
                self._sun_B = s_B / np.linalg.norm(s_B)
                rows.append((self.css.slot, s_B, r_sun, sigma))
        if self.mag_slot is not None and self.tamInMsg.isLinked() and self.tamInMsg.isWritten():
            b_ref = np.asarray(self.magFieldInMsg().magField_N)
            sigma = self.mag_noise_t / max(np.linalg.norm(b_ref), 1e-12)
            rows.append((self.mag_slot, np.asarray(self.tamInMsg().tam_S), b_ref, sigma))
        if not rows:
            return _NO_VECTORS
        return {
            "t_us": np.full(len(rows), t_us, np.uint64),
            "slot": np.array([r[0] for r in rows], np.uint8),
            "dir_sensor": np.array([r[1] for r in rows], np.float32),
            "ref_eci": np.array([r[2] for r in rows], np.float32),
            "sigma_rad": np.array([r[3] for r in rows], np.float32),
        }

    def _start(self, vectors: dict, stars: dict) -> None:
        f = self.filter._f
        try:
            if len(stars["t_us"]):
                f.init_from_star(list(stars["q_eci_to_tracker"][0]), int(stars["t_us"][0]), [0.0] * 3)
            elif len(vectors["t_us"]) >= 2:
                f.init_from_vectors({k: v[:2] for k, v in vectors.items()}, [0.0] * 3)
        except ValueError as e:
            self._count(getattr(e, "code", type(e).__name__))

    def _count(self, what: str) -> None:
        self.refused[what] = self.refused.get(what, 0) + 1

    def UpdateState(self, CurrentSimNanos: int) -> None:  # noqa: N802 (Basilisk's name)
        t_us = CurrentSimNanos // 1000
        f = self.filter._f
        running = f.initialised and not f.reinit_requested
        if running:
            try:
                f.propagate(list(self.imuInMsg().AngVelPlatform), t_us)
            except ValueError as e:
                self._count(getattr(e, "code", "error"))
        vectors, stars = self._vectors(t_us), self._star(t_us)
        if not running:
            self._start(vectors, stars)
        elif len(vectors["t_us"]) + len(stars["t_us"]):
            self.updates += 1
            f.update(vectors, stars)
        self._write(CurrentSimNanos)

    def _write(self, CurrentSimNanos: int) -> None:
        e = self.filter._f.estimate()
        out = messaging.NavAttMsgPayload()
        if e is not None:
            q = e["q_eci_to_body"][0]
            out.timeTag = CurrentSimNanos * 1e-9
            out.sigma_BN = list(q_to_mrp(q))
            out.omega_BN_B = [float(x) for x in e["rate_rad_s"][0]]
            out.vehSunPntBdy = list(self._sun_B)
            p = self.filter._f.covariance()
            self.history.append((CurrentSimNanos, q, e["sigma"][0], p[:3, :3]))
        self.attOutMsg.write(out, CurrentSimNanos, self.moduleID)


_NO_STARS = {"t_us": np.zeros(0, np.uint64), "q_eci_to_tracker": np.zeros((0, 4), np.float32)}
_NO_VECTORS = {
    "t_us": np.zeros(0, np.uint64),
    "slot": np.zeros(0, np.uint8),
    "dir_sensor": np.zeros((0, 3), np.float32),
    "ref_eci": np.zeros((0, 3), np.float32),
    "sigma_rad": np.zeros(0, np.float32),
}
