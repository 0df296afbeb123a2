"""User-facing errors: one line, naming the field and the fix."""


class SilcsimError(Exception):
    """An error caused by the user's input or run conditions, shown as one line."""


class ConfigError(SilcsimError):
    """Bad configuration: unknown key, wrong unit, impossible value."""


class SimulationError(SilcsimError):
    """A run that cannot continue (blow-up, dt too large)."""
