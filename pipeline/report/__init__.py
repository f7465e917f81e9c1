"""Validation report: figures, self-contained HTML and multi-page PDF (docs/report.md).

- :mod:`pipeline.report.figures`: the figures (trajectory like the paper's
  Fig. 13, slope angle Fig. 14, loads Fig. 15, camera frames), drawn under a
  fixed style so the bytes do not depend on the user's matplotlibrc;
- :mod:`pipeline.report.writer`: ``write_report(ctx, html_path, pdf_path)``
  writes ``report.html`` (figures as base64 PNG, no script, no external link)
  and ``report.pdf`` (PdfPages, fixed metadata), both atomically.

The context ``ctx`` is built from a run's processed folder by
:func:`pipeline.stages.report_context`. ``pipeline.report.studies`` (if
present) belongs to the parametric studies.
"""
