"""``mctsep report``: an offline HTML report of a run folder (plots, tables, tree viewer).

``build_report(run_dir)`` writes ``<run>/report.html``, ``<run>/plots/*.png`` and one page per
saved search tree under ``<run>/trees/``. Nothing is fetched from the network: CSS and JS are
inline and the images sit next to the page, so the folder can be copied and opened anywhere.
"""

from mctsep.report.build import build_report

__all__ = ["build_report"]
