"""Compatibility only: the paper's printed values are :mod:`ehss_design.studies.printed`.

The comparisons that used to live here are :mod:`ehss_design.studies.audit`
(:func:`~ehss_design.studies.audit.audit`, :func:`~ehss_design.studies.audit.coverage`,
:func:`~ehss_design.studies.audit.summary`). This module keeps :data:`PRINTED` importable
for callers not yet re-pointed; it imports data only, so it cannot form an import cycle.
"""

from ehss_design.studies.printed import PRINTED

__all__ = ["PRINTED"]
