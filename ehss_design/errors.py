"""The toolkit's exception types: bad user input, and a computation that failed.

The command line turns an :class:`InputError` into one line and exit status 2,
and a :class:`ComputationError` (a diverged simulation, an unstable design the
user asked to gate on) into one line and exit status 1.
"""

__all__ = ["InputError", "ComputationError"]


class InputError(ValueError):
    """Bad user input: names the field and the offending value.

    Parameters
    ----------
    field : str
        Name of the input (e.g. ``"plant.m"``, ``"--bandwidth"``).
    value : object
        The value given.
    reason : str
        What is wrong with it, e.g. ``"must be finite and > 0"``.
    """

    def __init__(self, field: str, value, reason: str):
        self.field = field
        self.value = value
        self.reason = reason
        shown = repr(value)
        if len(shown) > 120:
            shown = shown[:117] + "..."
        super().__init__(f"{field} = {shown}: {reason}")


class ComputationError(RuntimeError):
    """A computation on valid input failed (e.g. a simulation diverged)."""
