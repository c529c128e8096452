"""Analyses built on the simulator (the layer above ``certificates`` and ``simulation``).

* :mod:`designkit.analysis.validate` — Monte Carlo validation of the certified α₀ of Theorem 2;
* :mod:`designkit.analysis.law_evaluation` — reach statistics of feedback laws on (9);
* :mod:`designkit.analysis.loop_input` — the input u(t) along a trajectory of (7), for the
  Gramian along the loop.

They run the simulator, so they cannot live in ``feedback`` or ``observability`` (both below it).
"""
