"""What the machine measures: the measured signals and the sensors that read them.

A controller may read only what a real erection mechanism measures
(:data:`MEASUREMENT_NAMES`): the erection angle (an absolute encoder), the
erection rate (only where a rate sensor is fitted; otherwise a sampled
controller gets a filtered difference of the encoder), the four chamber
pressures and the two cylinder extensions (linear transducers).
:func:`true_measurements` gives their true values from the plant state; a
:class:`Sensor` turns a true value into a reading (bias, noise, quantization)
and :class:`Sensors` holds one per signal.

The sensors act on a sampled controller only (``simulate(...,
sample_time=T)``): noise and quantization make the readings piecewise
constant between samples, which a continuous-time loop cannot represent.

Layer: model.
"""

import math
from dataclasses import dataclass, field, fields

import numpy as np

from .._jit import njit
from .._validate import check_field, check_real
from ..errors import ParameterError
from .dynamics import cylinder_kinematics, cylinder_offset

__all__ = ["MEASUREMENT_NAMES", "MEASUREMENT_UNITS", "N_MEASUREMENTS", "true_measurements",
           "true_measurements_at", "sensor_reading", "Sensor", "Sensors", "encoder",
           "SENSOR_FIELDS", "realistic_sensors", "PRESSURE_FULL_SCALE", "RATE_FILTER"]

#: The signals a controller may read, in the order of :func:`true_measurements`.
MEASUREMENT_NAMES = ("theta", "theta_dot", "P_Z1", "P_F1", "P_Z2", "P_F2", "xp1", "xp2")
#: Their units.
MEASUREMENT_UNITS = ("rad", "rad/s", "Pa", "Pa", "Pa", "Pa", "m", "m")
N_MEASUREMENTS = len(MEASUREMENT_NAMES)


@njit
def true_measurements(x, p, out):
    """Write the true values of :data:`MEASUREMENT_NAMES` at plant state ``x`` into ``out``.

    Parameters
    ----------
    x : ndarray
        Plant state (:data:`erectctl.STATE_NAMES`; extra entries are ignored).
    p : ndarray
        Packed plant parameters.
    out : ndarray, shape (8,)
        theta [rad], theta_dot [rad/s], P_Z1, P_F1, P_Z2, P_F2 [Pa], xp1, xp2 [m].
    """
    true_measurements_at(x, cylinder_kinematics(x, p), out)


@njit
def true_measurements_at(x, kin, out):
    """:func:`true_measurements` with ``kin``, the tuple of
    :func:`erectctl.model.dynamics.cylinder_kinematics` at ``x``, given (a fused
    loop computes it once for the measurements and the plant)."""
    xp1, xp2, _a, _b, _c, _d, _e, _f = kin
    o1, o2 = cylinder_offset(0), cylinder_offset(1)
    out[0], out[1] = x[0], x[1]
    out[2], out[3], out[4], out[5] = x[o1 + 2], x[o1 + 3], x[o2 + 2], x[o2 + 3]
    out[6], out[7] = xp1, xp2


@njit
def sensor_reading(value, bias, noise, resolution):
    """A reading of ``value``: (value + bias + noise) rounded to a multiple of ``resolution``.

    ``noise`` is the noise sample of this reading [unit of value]; a
    ``resolution`` of 0 means no quantization.  Mid-tread rounding (a reading
    of 0 for |value| < resolution / 2), as an encoder counts.
    """
    v = value + bias + noise
    if resolution > 0.0:
        v = resolution * math.floor(v / resolution + 0.5)
    return v


def _field(default, unit, doc):
    return field(default=default, metadata=dict(unit=unit, doc=doc, lo=0.0, hi=math.inf,
                                                lo_open=False, hi_open=True))


@dataclass(frozen=True)
class Sensor:
    """One sensor: a bias, white noise and a quantization step, in the unit of its signal.

    Parameters
    ----------
    noise_sd : float
        Standard deviation of the noise of each reading, >= 0.
    bias : float
        Constant offset of every reading (any sign).
    resolution : float
        Quantization step, >= 0 (0: none).  An n-bit absolute encoder on one
        revolution has 2 pi / 2^n [rad] (:func:`encoder`).
    """

    noise_sd: float = _field(0.0, "signal unit", "standard deviation of the noise per reading")
    bias: float = field(default=0.0, metadata=dict(unit="signal unit", doc="constant offset",
                                                   lo=-math.inf, hi=math.inf, lo_open=True,
                                                   hi_open=True))
    resolution: float = _field(0.0, "signal unit", "quantization step (0: none)")

    def __post_init__(self):
        for f in fields(self):
            object.__setattr__(self, f.name, check_field(f"sensor.{f.name}",
                                                         getattr(self, f.name), f.metadata))

    @property
    def ideal(self) -> bool:
        """True if the reading is the true value."""
        return self.noise_sd == 0.0 and self.bias == 0.0 and self.resolution == 0.0


def encoder(bits: int, **kwargs: float) -> Sensor:
    """An absolute angle encoder with ``bits`` bits per revolution [rad].

    Examples
    --------
    >>> round(encoder(17).resolution * 1e6, 2)    # [urad]
    47.94
    """
    if isinstance(bits, bool) or not isinstance(bits, (int, np.integer)) or not 1 <= bits <= 40:
        raise ParameterError(f"encoder bits = {bits!r} must be an integer in [1, 40]")
    return Sensor(resolution=2.0 * math.pi / 2.0 ** int(bits), **kwargs)


#: The fields of :class:`Sensors` that are sensors, in the order of
#: :data:`MEASUREMENT_NAMES`.
SENSOR_FIELDS = MEASUREMENT_NAMES


@dataclass(frozen=True)
class Sensors:
    """The sensors of a sampled controller: one :class:`Sensor` per measured signal.

    Parameters
    ----------
    theta : Sensor
        Angle encoder [rad].
    theta_dot : Sensor or None
        Rate sensor [rad/s]; None: no rate sensor is fitted, and a controller
        that reads ``theta_dot`` gets the encoder's difference
        (theta_k - theta_{k-1}) / T through a first-order low-pass of time
        constant ``rate_filter``.
    P_Z1, P_F1, P_Z2, P_F2 : Sensor
        Pressure transducers [Pa].
    xp1, xp2 : Sensor
        Extension transducers [m].
    rate_filter : float
        Time constant of the rate estimate's low-pass [s], >= 0 (0: the raw
        difference).
    seed : int
        Seed of the noise (numpy's PCG64); the same seed gives the same run.

    Examples
    --------
    >>> s = Sensors(theta=encoder(17), theta_dot=None, rate_filter=5e-3)
    >>> s.theta_dot is None
    True
    """

    theta: Sensor = field(default_factory=Sensor)
    theta_dot: Sensor | None = field(default_factory=Sensor)
    P_Z1: Sensor = field(default_factory=Sensor)
    P_F1: Sensor = field(default_factory=Sensor)
    P_Z2: Sensor = field(default_factory=Sensor)
    P_F2: Sensor = field(default_factory=Sensor)
    xp1: Sensor = field(default_factory=Sensor)
    xp2: Sensor = field(default_factory=Sensor)
    rate_filter: float = 0.0
    seed: int = 0

    def __post_init__(self):
        for name in SENSOR_FIELDS:
            value = getattr(self, name)
            if name == "theta_dot" and value is None:
                continue
            if isinstance(value, dict):
                value = Sensor(**value)
                object.__setattr__(self, name, value)
            if not isinstance(value, Sensor):
                raise ParameterError(f"sensors.{name} must be an erectctl.Sensor"
                                     + (" or None" if name == "theta_dot" else "")
                                     + f", got {type(value).__name__}")
        object.__setattr__(self, "rate_filter", check_real(
            "sensors.rate_filter", self.rate_filter, lo=0.0, hi_open=True, unit="s",
            what="time constant of the rate estimate's low-pass"))
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or self.seed < 0:
            raise ParameterError(f"sensors.seed = {self.seed!r} must be a non-negative integer")

    @property
    def rate_sensor(self) -> bool:
        """True if a rate sensor is fitted."""
        return self.theta_dot is not None

    def packed(self) -> np.ndarray:
        """Shape (8, 3) array of (noise_sd, bias, resolution) per measured signal.

        The row of ``theta_dot`` is zero when no rate sensor is fitted.
        """
        out = np.zeros((len(SENSOR_FIELDS), 3))
        for i, name in enumerate(SENSOR_FIELDS):
            s = getattr(self, name)
            if s is not None:
                out[i] = (s.noise_sd, s.bias, s.resolution)
        return out


#: Full scale of the realistic pressure transducers [Pa] (400 bar).
PRESSURE_FULL_SCALE = 40e6
#: Time constant of the realistic rate estimate's low-pass [s].
RATE_FILTER = 5e-3


def realistic_sensors(seed: int = 0) -> Sensors:
    """Sensors typical of an industrial erection mechanism, without a rate sensor.

    * theta: a 17-bit absolute encoder (:func:`encoder`, 47.9 urad), no
      noise or bias (a calibrated encoder's error is its count);
    * theta_dot: none; the controller gets the encoder's difference through
      a low-pass of :data:`RATE_FILTER` = 5 ms;
    * P_Z1, P_F1, P_Z2, P_F2: transducers of 40 MPa full scale read by a
      16-bit converter (resolution 40 MPa / 2^16 = 610 Pa) with white noise
      of 0.1 % of full scale (40 kPa standard deviation);
    * xp1, xp2: extension transducers (magnetostrictive, in the cylinder)
      with 1 um resolution and 1 um noise.

    docs/model.md (Sensors of the sampled loop) gives the source or the
    assumption behind each value and why 5 ms.

    Parameters
    ----------
    seed : int
        Seed of the noise.

    Returns
    -------
    Sensors

    Examples
    --------
    >>> s = realistic_sensors()
    >>> s.rate_sensor, s.rate_filter
    (False, 0.005)
    >>> round(s.P_Z1.resolution, 1)
    610.4
    """
    fs = PRESSURE_FULL_SCALE
    pressure = Sensor(noise_sd=1e-3 * fs, resolution=fs / 2.0 ** 16)
    extension = Sensor(noise_sd=1e-6, resolution=1e-6)
    return Sensors(theta=encoder(17), theta_dot=None, P_Z1=pressure, P_F1=pressure,
                   P_Z2=pressure, P_F2=pressure, xp1=extension, xp2=extension,
                   rate_filter=RATE_FILTER, seed=seed)
