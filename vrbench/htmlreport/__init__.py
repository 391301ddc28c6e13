"""The HTML report of a run directory (``RUN/report/index.html``).

One concept per module: :mod:`~vrbench.htmlreport.data` (reading a run, case status,
baseline, labels), :mod:`~vrbench.htmlreport.tables`, :mod:`~vrbench.htmlreport.figures`
(Figures 1 and 2), :mod:`~vrbench.htmlreport.tradeoff` (speed against accuracy, Pareto),
:mod:`~vrbench.htmlreport.imagesheet`, :mod:`~vrbench.htmlreport.viewsphere`,
:mod:`~vrbench.htmlreport.costmodel` (counters), :mod:`~vrbench.htmlreport.page` (HTML) and
:mod:`~vrbench.htmlreport.build` (putting it together).
"""

from vrbench.htmlreport.build import write_html_report

__all__ = ["write_html_report"]
