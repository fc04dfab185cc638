"""The one exception type for bad user input."""

__all__ = ["InputError"]


class InputError(ValueError):
    """Bad user input: names the field and the offending value.

    The command line turns it into one line on stderr and exit status 2.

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
        super().__init__(f"{field} = {value!r}: {reason}")
