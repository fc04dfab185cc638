"""HelperQueue: one item at a time to a helper process, the rest done here at finish."""

import io
import json
import struct

from ehss_design import workers

_SLOW_UPPER = ("import time; from ehss_design import workers; "
               "workers.serve(lambda b: (time.sleep(0.2), {'value': b.decode().upper()})[1])")


def test_the_helper_takes_the_front_and_this_process_the_back():
    helper = workers.HelperQueue(["-c", _SLOW_UPPER])
    for i in range(8):
        helper.put(i, f"item{i}".encode())
    here = []
    replies = helper.finish(here.append)
    assert here and 7 in here and 0 in replies              # the helper took item 0 first
    assert set(replies) | set(here) == set(range(8)) and not set(replies) & set(here)
    assert all(replies[i] == {"value": f"ITEM{i}", "error": None} for i in replies)
    assert not helper.alive


def test_a_helper_that_dies_leaves_the_rest_here():
    dead = workers.HelperQueue(["-c", "raise SystemExit(3)"])
    for i in range(3):
        dead.put(i, b"x")
    here = []
    replies = dead.finish(here.append)
    assert replies == {} and here == [2, 1]     # item 0 died with the helper: no reply, the caller redoes it
    assert not dead.alive


def test_serve_replies_errors_and_goes_on():
    payloads = [b"1", b"oops", b"3"]
    stdin = io.BytesIO(b"".join(struct.pack("<Q", len(p)) + p for p in payloads))
    stdout = io.BytesIO()
    workers.serve(lambda b: {"double": 2 * int(b)}, stdin, stdout)
    lines = [json.loads(line) for line in stdout.getvalue().decode().splitlines()]
    assert lines[0] == {"double": 2, "error": None} and lines[2] == {"double": 6, "error": None}
    assert lines[1]["error"].startswith("ValueError")


def test_abort_stops_the_helper_and_drops_the_queue():
    helper = workers.HelperQueue(["-c", _SLOW_UPPER])
    for i in range(5):
        helper.put(i, b"x")
    helper.abort()
    assert not helper.alive and not helper._pending
