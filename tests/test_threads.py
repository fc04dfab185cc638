"""ehss_design.threads: one BLAS thread while the toolkit computes, the previous setting restored after."""

import threading

import pytest

threadpoolctl = pytest.importorskip("threadpoolctl")

from ehss_design.threads import on_one_blas_thread, single_blas_thread  # noqa: E402


def _blas_threads():
    return {i["filepath"]: i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"}


def test_limited_inside_restored_after_and_reentrant():
    import numpy  # noqa: F401 - loads the BLAS library

    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        assert before and set(before.values()) == {2}
        with single_blas_thread():
            assert set(_blas_threads().values()) == {1}
            with single_blas_thread():                     # nested: still one, not restored early
                assert set(_blas_threads().values()) == {1}
            assert set(_blas_threads().values()) == {1}
        assert _blas_threads() == before


def test_another_thread_leaving_does_not_restore_early():
    import numpy  # noqa: F401

    @on_one_blas_thread
    def work():
        return set(_blas_threads().values())

    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        with single_blas_thread():                      # the report, say, on the main thread
            worker = threading.Thread(target=work)      # a sweep's worker enters and leaves meanwhile
            worker.start()
            worker.join()
            assert set(_blas_threads().values()) == {1}
        assert set(_blas_threads().values()) == {2}
        assert work() == {1}                            # the decorator alone


def test_an_exception_restores_the_setting():
    import numpy  # noqa: F401

    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        with pytest.raises(ZeroDivisionError):
            with single_blas_thread():
                1 / 0
        assert set(_blas_threads().values()) == {2}
