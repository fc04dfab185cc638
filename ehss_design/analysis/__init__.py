"""Analysis layer: linear verification of the designed controllers and the observers' error tracking.

Modules (each returns frozen :class:`~ehss_design.results.Result` dataclasses of numbers and settings):

* :mod:`~ehss_design.analysis.linearize`: operating points at rest, linearisation in scaled coordinates;
* :mod:`~ehss_design.analysis.margins`: margins of a loop (python-control on its transfer function);
* :mod:`~ehss_design.analysis.sampled`: the sampled-data check with the design's discrete controller;
* :mod:`~ehss_design.analysis.closed_loop`: :func:`~ehss_design.analysis.closed_loop.analyze_closed_loop`
  for any registered controller;
* :mod:`~ehss_design.analysis.transfer`: helpers for :class:`control.TransferFunction` objects;
* :mod:`~ehss_design.analysis.estimation`, :mod:`~ehss_design.analysis.noise`,
  :mod:`~ehss_design.analysis.time_domain`: the CFO's and the ESO's estimation-error transfer
  functions, noise gains and simulated confirmation;
* :mod:`~ehss_design.analysis.tracking`: :func:`~ehss_design.analysis.tracking.analyze_observers`,
  the CFO against the ESO.
"""
