"""The exceptions of the package: each names what was refused."""


class ConfigError(ValueError):
    """A configuration was refused; ``field`` is its key, e.g. ``gyro.arw_deg_sqrt_s``
    or ``vector_sensors[2].field_noise`` (empty when the simulator's scenario file was
    refused as a whole; the message then names the key)."""

    def __init__(self, message: str, field: str) -> None:
        super().__init__(message)
        self.field = field


class FilterError(ValueError):
    """The filter refused an input and is exactly as it was before the call; ``code``
    names the cause (``NonFinite``, ``RateOutOfRange``, ``BadTimeStep``,
    ``NotInitialised``, ...)."""

    def __init__(self, message: str, code: str) -> None:
        super().__init__(message)
        self.code = code
