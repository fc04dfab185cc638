"""Work shared between this process and one helper process, one item at a time.

Two slow jobs run beside the computations: compiling the engine kernels of a
fresh install (:func:`ehss_design.simulation.kernels.compiling`) and saving
the report's figures (:class:`ehss_design.presentation.report.figures.FigureWriter`).
Both hand items to a helper process, started as ``python -c``/``-m`` (it
imports the toolkit only, never the caller's script), through a
:class:`HelperQueue`: a feeder thread gives the helper one item at a time and
reads its one-line JSON reply before it gives the next. So when this process
is done with its own work, :meth:`HelperQueue.finish` takes the items the
helper has not started (from the back of the queue; the helper takes the
front) and does them here, beside it: both cores work on the rest.

The helper side is :func:`serve` (:func:`serve_and_exit` in a helper process). The wire format is a little-endian 8-byte
length, then the payload, on the helper's stdin; one JSON object per line on
its stdout.
"""

import collections
import json
import os
import struct
import subprocess
import sys
import threading
from pathlib import Path

__all__ = ["HelperQueue", "serve", "serve_and_exit"]

_HEADER = struct.Struct("<Q")


class HelperQueue:
    """Items for one helper process, handed over one at a time.

    Parameters
    ----------
    argv : list of str
        The helper's arguments after ``sys.executable`` (``["-m", module]`` or
        ``["-c", code]``); it must call :func:`serve`.
    env : dict, optional
        Extra environment variables of the helper. The package's parent
        directory is put on its ``PYTHONPATH``, so a source checkout works.

    If the helper cannot start, or dies, :attr:`alive` is false and whatever
    it did not confirm is done here by :meth:`finish`.
    """

    def __init__(self, argv, env=None):
        self.replies = {}                     # key -> the helper's reply
        self._pending = collections.deque()   # (key, payload) not yet taken
        self._condition = threading.Condition()
        self._closing = False
        self._started = False                 # the feeder has taken its first item (or stopped)
        root = str(Path(__file__).resolve().parents[1])
        environment = dict(os.environ, **(env or {}))
        environment["PYTHONPATH"] = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p)
        try:
            self._process = subprocess.Popen([sys.executable, *argv], stdin=subprocess.PIPE,
                                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=environment)
        except OSError:
            self._process = self._feeder = None
            return
        self._feeder = threading.Thread(target=self._feed, name="ehss-helper-feeder", daemon=True)
        self._feeder.start()

    @property
    def alive(self) -> bool:
        """Whether the helper is running."""
        return self._process is not None and self._process.poll() is None

    def put(self, key, payload: bytes) -> None:
        """Queue ``payload`` (the helper's reply will be ``replies[key]``)."""
        with self._condition:
            self._pending.append((key, payload))
            self._condition.notify()

    def _take(self, wait: bool):
        with self._condition:
            while wait and not self._pending and not self._closing:
                self._condition.wait()
            if not self._pending:
                return None
            if wait:
                self._started = True
                self._condition.notify_all()
                return self._pending.popleft()
            return self._pending.pop()

    def _feed(self):
        """Give the helper one payload at a time and collect the replies (a thread: only pipe I/O)."""
        pipe_in, pipe_out = self._process.stdin, self._process.stdout
        try:
            while (item := self._take(wait=True)) is not None:
                pipe_in.write(_HEADER.pack(len(item[1])) + item[1])
                pipe_in.flush()
                line = pipe_out.readline()
                if not line:
                    return                  # the helper died: finish() does the rest here
                try:
                    reply = json.loads(line)
                except ValueError:
                    return
                with self._condition:
                    self.replies[item[0]] = reply
        except (OSError, ValueError):
            return
        finally:
            with self._condition:
                self._started = True
                self._condition.notify_all()
            try:
                pipe_in.close()
            except OSError:
                pass

    def finish(self, here) -> dict:
        """Call ``here(key)`` for each item the helper has not started, wait for it; returns :attr:`replies`.

        Items the helper took but did not confirm (it died) have no reply:
        the caller does those here too.
        """
        with self._condition:
            self._closing = True
            self._condition.notify_all()
            if self._feeder is not None:        # the helper's first item is its own, however soon we finish
                self._condition.wait_for(lambda: self._started, timeout=10)
        while (item := self._take(wait=False)) is not None:
            here(item[0])
        if self._process is not None:
            self._feeder.join(timeout=600)
            try:
                self._process.wait(timeout=60)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
            self._release()
        return self.replies

    def abort(self) -> None:
        """Stop the helper without waiting; nothing more is done."""
        with self._condition:
            self._closing = True
            self._pending.clear()
            self._condition.notify_all()
        if self._process is not None:
            self._process.kill()
            self._process.wait()
            self._release()

    def _release(self):
        for pipe in (self._process.stdin, self._process.stdout):
            try:
                pipe.close()
            except OSError:
                pass
        self._process = None


def serve(handle, stdin=None, stdout=None) -> None:
    """The helper's loop: ``handle(payload) -> dict`` for each payload, one JSON line each, until stdin closes.

    An exception in ``handle`` is replied as ``{"error": "Type: message"}``
    and the loop goes on.
    """
    stdin = stdin or sys.stdin.buffer
    stdout = stdout or sys.stdout.buffer
    while True:
        header = stdin.read(_HEADER.size)
        if len(header) < _HEADER.size:
            return
        data = stdin.read(_HEADER.unpack(header)[0])
        try:
            reply = {**handle(data), "error": None}
        except Exception as exc:  # noqa: BLE001 - reported; the caller does the item itself
            reply = {"error": f"{type(exc).__name__}: {exc}"}
        stdout.write((json.dumps(reply) + "\n").encode("utf-8"))
        stdout.flush()


def serve_and_exit(handle) -> None:
    """A helper's whole life: :func:`serve` on the standard streams, then leave at once.

    ``os._exit`` skips the interpreter's teardown, which takes most of a
    second once numba has compiled (freeing its objects one by one) and which
    :meth:`HelperQueue.finish` would wait for. Nothing is lost: every reply is
    flushed and every file the handler wrote is closed before its reply.
    """
    serve(handle)
    os._exit(0)
