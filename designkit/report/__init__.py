"""The certificate report: one self-contained HTML page, ``certificate.json`` and the figures.

:func:`designkit.report.build.build_report` resolves the inputs into a
:class:`~designkit.report.context.ReportContext`, runs every stage of
:data:`designkit.report.stages.STAGES` (each ``section(ctx)`` of :mod:`designkit.report.sections`
hands a :class:`designkit.sections.SectionResult`) and the paper's claims of ``proofs/``, and
writes ``report.html``, ``certificate.json`` and ``figures/``.  ``designkit report`` is its
command-line face.

This package module imports nothing, so that a light piece of the report layer (the derivation
JSON of ``designkit derive``, :mod:`designkit.report.inputs`) can be imported without the whole
pipeline; import from the submodules.
"""
