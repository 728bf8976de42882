"""The CubeSat MEKF from Python (bindings/python/README.md).

The filter is the flight software's own f32 multiplicative quaternion Kalman filter
(ekf-core), compiled into the extension module ``mekf._mekf``. Units are SI (rad, rad/s,
T, s), time stamps are integer microseconds on one clock, quaternions are scalar last
and map ECI to body (or to the star tracker, for its solutions).

Inputs and outputs are numpy structured arrays with the dtypes below; a whole recording
goes through :func:`replay` in one call, at the speed of the Rust loop.
"""

from __future__ import annotations

from typing import Any, Mapping, Optional, Tuple, Union

import numpy as np

from . import _mekf
from ._errors import ConfigError, FilterError
from ._mekf import (
    FUSED,
    GATED,
    INVALID,
    MAX_SET,
    MAX_VECTOR_SENSORS,
    STARTED,
    UNUSED,
    Config,
)

__all__ = [
    "Config",
    "ConfigError",
    "FilterError",
    "Mekf",
    "replay",
    "read_measurements",
    "replay_file",
    "GYRO_DTYPE",
    "STAR_DTYPE",
    "VECTOR_DTYPE",
    "ESTIMATE_DTYPE",
    "REPORT_DTYPE",
    "FUSED",
    "GATED",
    "INVALID",
    "STARTED",
    "UNUSED",
    "MAX_SET",
    "MAX_VECTOR_SENSORS",
    "SENSOR_STAR",
]

# The dtypes are aligned (``align=True``): every field starts on its own alignment.

#: A gyro sample: time (µs) and rate (rad/s, body axes, bias included).
GYRO_DTYPE = np.dtype([("t_us", "<u8"), ("rate", "<f4", (3,))], align=True)
#: A star-tracker solution: the tick that received it (µs), its image time (µs) and its
#: quaternion ECI → tracker, scalar last.
STAR_DTYPE = np.dtype([("tick_us", "<u8"), ("t_us", "<u8"), ("q_eci_to_tracker", "<f4", (4,))], align=True)
#: A vector measurement (sun sensor, magnetometer): time (µs), the sensor's slot in the
#: configuration's ``vector_sensors``, the measured direction in the sensor frame (any
#: non-zero length), the same direction in ECI from the on-board model, and its 1σ per
#: axis in rad (0: the configured one).
VECTOR_DTYPE = np.dtype(
    [
        ("t_us", "<u8"),
        ("slot", "u1"),
        ("dir_sensor", "<f4", (3,)),
        ("ref_eci", "<f4", (3,)),
        ("sigma_rad", "<f4"),
    ],
    align=True,
)
#: An estimate: the tick (µs), the filter's time (µs), attitude ECI → body (scalar last,
#: q4 ≥ 0), gyro bias (rad/s), bias-corrected rate (rad/s) and 1σ (attitude about the
#: body axes, rad ×3; bias, rad/s ×3).
ESTIMATE_DTYPE = np.dtype(
    [
        ("tick_us", "<u8"),
        ("t_us", "<u8"),
        ("q_eci_to_body", "<f4", (4,)),
        ("gyro_bias_rad_s", "<f4", (3,)),
        ("rate_rad_s", "<f4", (3,)),
        ("sigma", "<f4", (6,)),
    ],
    align=True,
)
#: What became of one measurement: the tick (µs), its time (µs), the sensor (0 the star
#: tracker, 1 + slot a vector sensor), the outcome (FUSED, GATED, INVALID, STARTED,
#: UNUSED), the error's name when INVALID, NIS over the gate threshold, NIS, degrees of
#: freedom, innovation (rad) and its variance (rad²), and the measurement's age when
#: fused (s). NaN where the filter did not test it.
REPORT_DTYPE = np.dtype(
    [
        ("tick_us", "<u8"),
        ("t_us", "<u8"),
        ("sensor", "u1"),
        ("outcome", "u1"),
        ("error", "U24"),
        ("test_ratio", "<f4"),
        ("nis", "<f4"),
        ("dof", "u1"),
        ("innov", "<f4", (3,)),
        ("innov_var", "<f4", (3,)),
        ("age_s", "<f4"),
    ],
    align=True,
)
#: The report's sensor number of the star tracker (a vector sensor is 1 + its slot).
SENSOR_STAR = 0


def _as(a: Optional[np.ndarray], dtype: np.dtype, name: str) -> np.ndarray:
    """``a`` as a structured array of ``dtype`` (empty when None), fields checked."""
    if a is None:
        return np.zeros(0, dtype)
    a = np.asarray(a)
    if a.dtype == dtype and a.ndim == 1:
        return a
    if a.dtype.names is None:
        raise TypeError(f"{name}: expected a structured array of mekf's dtype, got {a.dtype}")
    missing = [f for f in dtype.names if f not in a.dtype.names and f != "tick_us"]
    if missing:
        raise TypeError(f"{name}: no field {', '.join(missing)}; expected {dtype}")
    out = np.zeros(a.shape[0] if a.ndim else 1, dtype)
    for f in dtype.names:
        if f in a.dtype.names:
            out[f] = a[f]
    if "tick_us" in dtype.names and "tick_us" not in a.dtype.names:
        out["tick_us"] = out["t_us"]
    return out


def _column(x: np.ndarray) -> np.ndarray:
    """``x`` contiguous and aligned (a copy when it is not)."""
    x = np.ascontiguousarray(x)
    if x.ctypes.data % x.dtype.alignment:
        x = x.copy()
    return x


def _columns(a: np.ndarray) -> dict:
    """The fields of a structured array as contiguous, aligned arrays (what _mekf
    reads)."""
    return {f: _column(a[f]) for f in a.dtype.names}


def _structured(cols: Mapping[str, Any], dtype: np.dtype) -> np.ndarray:
    n = len(cols[dtype.names[0]])
    out = np.zeros(n, dtype)
    for f in dtype.names:
        if f in cols:
            out[f] = cols[f]
    return out


class Mekf:
    """One filter, called sample by sample.

    ``Mekf(config)`` is not initialised; start it with :meth:`init`,
    :meth:`init_from_star` or :meth:`init_from_vectors`. Every refused input raises
    :class:`FilterError` and leaves the filter as it was.
    """

    def __init__(self, config: Config) -> None:
        if not isinstance(config, Config):
            config = Config(config)
        self.config = config
        self._f = _mekf.Filter(config)

    def init(self, q_eci_to_body, gyro_bias_rad_s, t_us: int) -> None:
        """Start from an attitude (scalar last) and gyro bias (rad/s) at ``t_us``."""
        self._f.init(_vec(q_eci_to_body, 4), _vec(gyro_bias_rad_s, 3), int(t_us))

    def init_from_star(self, q_eci_to_tracker, t_us: int, gyro_bias_rad_s=(0.0, 0.0, 0.0)) -> None:
        """Start from a star-tracker solution taken at ``t_us``."""
        self._f.init_from_star(_vec(q_eci_to_tracker, 4), int(t_us), _vec(gyro_bias_rad_s, 3))

    def init_from_vectors(self, vectors: np.ndarray, gyro_bias_rad_s=(0.0, 0.0, 0.0)) -> None:
        """Start from two (TRIAD, the first matched exactly) or more (QUEST)
        simultaneous vector measurements (``VECTOR_DTYPE``)."""
        v = _as(vectors, VECTOR_DTYPE, "vectors")
        self._f.init_from_vectors(_columns(v), _vec(gyro_bias_rad_s, 3))

    def propagate(self, rate_rad_s, t_us: int) -> None:
        """Propagate on a gyro sample (rad/s, body axes, bias included) at ``t_us``."""
        self._f.propagate(_vec(rate_rad_s, 3), int(t_us))

    def update(self, vectors: Optional[np.ndarray] = None, stars: Optional[np.ndarray] = None) -> np.ndarray:
        """Fuse vector measurements (``VECTOR_DTYPE``) and star solutions
        (``STAR_DTYPE``) as one set, at most ``MAX_SET``; each measurement at its own
        time within the latency limit. Returns the report (``REPORT_DTYPE``)."""
        v = _as(vectors, VECTOR_DTYPE, "vectors")
        s = _as(stars, STAR_DTYPE, "stars")
        return _structured(self._f.update(_columns(v), _columns(s)), REPORT_DTYPE)

    def estimate(self) -> Optional[np.void]:
        """The estimate (one ``ESTIMATE_DTYPE`` record), or None before a start."""
        cols = self._f.estimate()
        return None if cols is None else _structured(cols, ESTIMATE_DTYPE)[0]

    def covariance(self) -> Optional[np.ndarray]:
        """P, 6×6 float32: attitude error about the body axes (rad) then gyro bias
        (rad/s); None before a start."""
        return self._f.covariance()

    def health(self) -> dict:
        """Counters per sensor, propagations, refused samples, recoveries, trace P."""
        return self._f.health()

    @property
    def initialised(self) -> bool:
        return self._f.initialised

    @property
    def reinit_requested(self) -> bool:
        return self._f.reinit_requested


def _vec(x, n: int) -> list:
    a = np.asarray(x, dtype=np.float64).reshape(-1)
    if a.shape[0] != n:
        raise ValueError(f"expected {n} numbers, got {a.shape[0]}")
    return [float(v) for v in a]


def replay(
    gyro: np.ndarray,
    stars: Optional[np.ndarray] = None,
    suns: Optional[np.ndarray] = None,
    mags: Optional[np.ndarray] = None,
    *,
    config: Config,
    return_counts: bool = False,
) -> Union[Tuple[np.ndarray, np.ndarray], Tuple[np.ndarray, np.ndarray, dict]]:
    """A whole recording through a new filter, in one call (no Python per sample).

    ``gyro`` is ``GYRO_DTYPE``, ``stars`` ``STAR_DTYPE`` (without ``tick_us`` each
    arrives at its image time), ``suns`` and ``mags`` ``VECTOR_DTYPE``; each sorted by
    time. The ticks are their distinct times. Per tick, while the filter runs, the gyro
    sample propagates it and the tick's set is fused: sun rows, magnetometer rows, then
    star rows. Until it runs, a star solution starts it (zero bias), else the set's first
    two vector rows do. Returns the estimate after every tick with one
    (``ESTIMATE_DTYPE``) and one report row per measurement (``REPORT_DTYPE``); with
    ``return_counts``, also a dict of the gyro samples not used (``gyro_refused``,
    ``gyro_before_start``) and the filter's ``health`` at the end.
    """
    inputs = {
        "gyro": _columns(_as(gyro, GYRO_DTYPE, "gyro")),
        "stars": _columns(_as(stars, STAR_DTYPE, "stars")),
        "suns": _columns(_as(suns, VECTOR_DTYPE, "suns")),
        "mags": _columns(_as(mags, VECTOR_DTYPE, "mags")),
    }
    est, rep, counts = _mekf.replay(config, inputs)
    out = _structured(est, ESTIMATE_DTYPE), _structured(rep, REPORT_DTYPE)
    return (*out, counts) if return_counts else out


def read_measurements(path: str, scenario: str) -> dict:
    """``measurements.csv`` (the simulator's format, host-sim/README.md "Your own data")
    read by the simulator's own reader, for a built-in scenario name or scenario TOML
    path (the star tracker's mounting, the magnetometer's noise): a dict of structured
    arrays ``gyro``, ``stars``, ``suns``, ``mags`` for :func:`replay`."""
    cols = _mekf.read_measurements(str(path), str(scenario))
    return {
        "gyro": _structured(cols["gyro"], GYRO_DTYPE),
        "stars": _structured(cols["stars"], STAR_DTYPE),
        "suns": _structured(cols["suns"], VECTOR_DTYPE),
        "mags": _structured(cols["mags"], VECTOR_DTYPE),
    }


def replay_file(path: str, scenario: str) -> np.ndarray:
    """The simulator's own replay of ``measurements.csv`` (``host-sim replay``): the
    estimate after every tick with one, fields ``tick_us``, ``q_eci_to_body``,
    ``gyro_bias_rad_s``, ``sigma`` of ``ESTIMATE_DTYPE``."""
    return _structured(_mekf.replay_file(str(path), str(scenario)), ESTIMATE_DTYPE)
