import os

os.environ.setdefault("MPLBACKEND", "Agg")
# Every matrix of the suite is small: BLAS threads only cost time (see ehss_design.threads); set before
# numpy is imported, and inherited by the subprocesses the tests start.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
