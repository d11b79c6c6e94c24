"""Exceptions raised by erectctl."""

__all__ = ["ParameterError", "OperatingPointError", "HoldStateError", "OutputError"]


class ParameterError(ValueError):
    """A parameter is missing, malformed or outside its allowed range.

    The message names the field (``group.name``), the offending value and the
    allowed range or type.
    """


class OperatingPointError(ValueError):
    """No operating point (hold) exists for the requested conditions."""


class HoldStateError(OperatingPointError):
    """A controller has no state at a hold, so its loop has no linear model there.

    The plant's hold exists; what is missing is the controller's: its
    ``hold_state`` (or a state where the held law gives the hold's commands
    and rests), or the states it leaves out of its linear model act there.
    The message names the controller, the angle and how to give the state.
    """


class OutputError(ValueError):
    """An output location cannot be written (found before any computation).

    The message names the path and what is wrong with it (not a directory,
    not writable, a target name taken by a directory).
    """
