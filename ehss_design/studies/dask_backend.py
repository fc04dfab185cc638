"""Running the tasks of a study on dask.distributed: connect, map as completed, close.

``dask`` is an optional extra (``pip install 'ehss-design[dask]'``); nothing
here imports it before it is asked for. ``"local"`` starts a ``LocalCluster``
of single-threaded worker processes on this machine; ``"tcp://HOST:PORT"``
(or ``tls://``, ``inproc://``, ``ucx://``) connects to a running scheduler; a
``Client`` is used as it is and never closed here.

A task sent to a worker must be importable there: the built-in controllers
are, a controller a script registered at run time is not (run such sweeps
locally, or register it in a module the workers import).
"""

import contextlib

from ehss_design.errors import InputError

__all__ = ["DASK_INSTALL_HINT", "connect_dask", "close_dask", "dask_client", "backend_name", "map_unordered",
           "inside_worker"]

DASK_INSTALL_HINT = "needs dask.distributed: pip install 'ehss-design[dask]'"
_SCHEMES = ("tcp://", "tls://", "inproc://", "ucx://")


def connect_dask(address, **cluster_options):
    """A ``dask.distributed.Client`` for ``address``.

    Parameters
    ----------
    address : str
        ``"local"``: a ``LocalCluster`` (default 2 single-threaded worker
        processes, no dashboard; ``cluster_options`` override, e.g.
        ``n_workers=4`` or ``processes=False``). ``"tcp://HOST:PORT"``: a running
        scheduler (``timeout`` in ``cluster_options``, default 10 s).

    Returns
    -------
    distributed.Client
        Close it with :func:`close_dask` (which also stops a cluster started here).

    Raises
    ------
    InputError
        Without dask.distributed (naming how to install it), for an address that
        is neither ``"local"`` nor a scheduler URL, or when the scheduler cannot be reached.
    """
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise InputError("--dask", address, DASK_INSTALL_HINT) from None
    if address == "local":
        options = {"n_workers": 2, "threads_per_worker": 1, "processes": True, "dashboard_address": None}
        options.update(cluster_options)
        cluster = LocalCluster(**options)
        try:
            client = Client(cluster)
        except BaseException:
            cluster.close()
            raise
        client._ehss_owns_cluster = cluster
        client._ehss_label = "local"
        return client
    if not isinstance(address, str) or not address.startswith(_SCHEMES):
        raise InputError("--dask", address, "expected 'local' or a scheduler address tcp://HOST:PORT")
    try:
        client = Client(address, timeout=cluster_options.get("timeout", 10))
    except (OSError, TimeoutError) as exc:
        raise InputError("--dask", address, f"cannot connect to the scheduler ({exc})") from None
    client._ehss_label = address
    return client


def close_dask(client) -> None:
    """Close a client of :func:`connect_dask` and the ``LocalCluster`` it started (if any)."""
    cluster = getattr(client, "_ehss_owns_cluster", None)
    try:
        client.close()
    finally:
        if cluster is not None:
            cluster.close()


@contextlib.contextmanager
def dask_client(dask):
    """``None`` -> ``None`` (run locally); an address -> a client closed on exit; a client -> itself."""
    if dask is None:
        yield None
        return
    if isinstance(dask, str):
        client = connect_dask(dask)
        try:
            yield client
        finally:
            close_dask(client)
        return
    yield dask


def backend_name(dask) -> str:
    """``"local"``, ``"dask local"``, ``"dask tcp://..."`` or ``"dask client"`` (a setting of the result)."""
    if dask is None:
        return "local"
    if isinstance(dask, str):
        return f"dask {dask}"
    return "dask " + getattr(dask, "_ehss_label", "client")


def map_unordered(client, fn, items, keys, **kwargs):
    """Yield ``(key, fn(item, **kwargs))``: in order without a client, as completed on Dask.

    Futures not consumed when the caller stops (an interruption, ``stop_after``)
    are cancelled.
    """
    items, keys = list(items), list(keys)
    if client is None:
        for key, item in zip(keys, items):
            yield key, fn(item, **kwargs)
        return
    if not items:
        return
    from dask.distributed import as_completed

    futures = client.map(fn, items, **kwargs, pure=False)
    by_key = {f.key: k for f, k in zip(futures, keys)}
    try:
        for future in as_completed(futures):
            yield by_key[future.key], future.result()
    finally:
        client.cancel(futures)


def inside_worker() -> bool:
    """Whether this code runs in a dask.distributed worker (then the worker supplies the parallelism)."""
    import sys

    if "distributed" not in sys.modules:
        return False
    try:
        from distributed import get_worker

        get_worker()
        return True
    except (ImportError, ValueError):
        return False
