"""Reports: the jobs that compute, draw and write (a run's files, the model and design
reports, the paper's reproduction).  The only layer that combines figures and files."""

from .design import write_design_figures
from .model import write_model_report
from .render import render_html, versions
from .reproduce import reproduce
from .run import write_run

__all__ = [
    "render_html",
    "reproduce",
    "versions",
    "write_design_figures",
    "write_model_report",
    "write_run",
]
