"""The report's sections: one module per stage, each exposing ``section(ctx) -> SectionResult``.

Keys (and modules): ``problem``, ``embedding``, ``observability``, ``feedback``, ``observer``,
``local_stability``, ``lyapunov``, ``semiglobal``, ``simulations``.  Each module holds the
stage-specific *presentation* — which results are shown, the claims they become, the figures,
the prose — and calls the mathematics of the domain subpackages, which know nothing of the
report.  :data:`designkit.report.stages.STAGES` lists them in order, imported statically.

Why a layer of its own, directly under :mod:`designkit.report`, and not a ``section.py`` in
each subpackage: several sections need stages below *and above* their own subpackage — the
feedback section runs the simulator (which imports the feedback laws), the observability section
simulates the closed loop (7), the semiglobal section needs the Monte Carlo validation of
:mod:`designkit.analysis` (which imports the certificates).  Placed above every domain
subpackage, a section imports whatever it needs and no import goes up the pipeline.
"""
