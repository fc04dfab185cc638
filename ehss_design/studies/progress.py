"""The one progress reporter of the studies: a tqdm bar, quiet unless stderr is a terminal.

Every long computation of this layer (the per-point analyses and the runs of a
sweep, a Monte Carlo timing) reports through :class:`Progress`. It draws a
:mod:`tqdm` bar on ``stream`` (standard error by default) only when that stream
is a terminal and ``quiet`` is False, so logs, pipes, CI and notebooks' captured
output stay clean. A ``callback`` receives the same counts whether or not a bar
is drawn (for a GUI, a notebook widget or a test).
"""

import sys

__all__ = ["Progress", "is_terminal"]


def is_terminal(stream) -> bool:
    """Whether ``stream`` is an interactive terminal (False for files, pipes, captured output)."""
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):  # closed or not a real stream
        return False


class Progress:
    """Count finished items; draw a tqdm bar on a terminal.

    Parameters
    ----------
    total : int
        Number of items.
    initial : int
        Items already finished (a resumed sweep).
    label : str
        Shown before the bar (``"runs"``, ``"points"``).
    quiet : bool
        Never draw.
    stream : file, optional
        Where to draw (default :data:`sys.stderr`); nothing is drawn unless it is a terminal.
    callback : callable, optional
        ``callback(label, done, total, failed)`` after every update (and once at the start).
    unit : str
        tqdm's unit.

    Examples
    --------
    >>> with Progress(3, quiet=True) as bar:
    ...     bar.update(2, failed=1)
    >>> bar.done, bar.failed
    (2, 1)
    """

    def __init__(self, total: int, *, initial: int = 0, label: str = "runs", quiet: bool = False, stream=None,
                 callback=None, unit: str = "run"):
        stream = sys.stderr if stream is None else stream
        self.total, self.done, self.failed = int(total), int(initial), 0
        self.label = label
        self.callback = callback
        self.enabled = not quiet and is_terminal(stream)
        self._bar = None
        if self.enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=self.total, initial=self.done, desc=label, file=stream, unit=unit,
                             dynamic_ncols=True, leave=True, smoothing=0.1)
        self._notify()

    def describe(self, text: str) -> None:
        """Show ``text`` before the bar (the item in progress), when a bar is drawn."""
        if self._bar is not None:
            self._bar.set_description(text)

    def update(self, n: int = 1, failed: int = 0) -> None:
        """Count ``n`` more finished items, ``failed`` of them failed."""
        self.done += int(n)
        self.failed += int(failed)
        if self._bar is not None:
            if failed:
                self._bar.set_postfix(failed=self.failed, refresh=False)
            self._bar.update(int(n))
        self._notify()

    def _notify(self):
        if self.callback is not None:
            self.callback(self.label, self.done, self.total, self.failed)

    def close(self) -> None:
        """End the bar (idempotent)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
