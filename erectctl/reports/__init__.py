"""Reports: the paper comparison, the frequency-domain report and their figures.

Modules
-------
runs
    The comparison runs and what the report measures on them.
tables
    The paper's published metric tables (Tables 2-5).
comparison
    Tables, claim checks and ``reports/paper_comparison.md``.
discussion
    The comparison's discussion, measured on the runs.
study_sections
    The Markdown sections of the comparison's studies.
comparison_figures
    The figures of the comparison (the paper's Figures 10-17).
studies
    The comparison's studies beyond the paper's tables: energy audit,
    collision compensation, the RBF network, the sampled-data controllers.
frequency
    The frequency-domain report (self-contained HTML and its Markdown twin).
sampled_margins
    Its sampled-data section (Section 3b), computed as data and written.
cycles
    Its limit-cycle section: describing-function predictions beside the runs.
robustness
    A campaign's report.
overview
    The overview of several campaigns (``reports/robustness.md``).
assumptions
    The comparison's section "What our assumptions decide", from the
    assumption campaigns' folders.
document
    The report document model and its HTML and Markdown renderers.
format
    The number formats and labels every report writes with.

Layer: reports.  May import every layer below (model, controllers, blocks,
figures, simulation, analysis), never the command line.
"""

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    # what the lazy __getattr__ below returns, for type checkers (never run)
    from .comparison import (Claim, build_report, check_claims, discussion, format_tables,
                             summary_json, write_comparison)
    from .comparison_figures import (plot_errors, plot_inputs, plot_nn_estimate, plot_tracking,
                                     write_figures)
    from .runs import (FIGURE_NAMES, NN_CORRELATION_MIN, NN_SKIP, PAPER_FIGURES, SATURATION_WINDOW,
                       TRANSIENT_FACTOR, TRANSIENT_WINDOW, CaseRuns, Events, Transient, event_times,
                       lumped_uncertainty, nn_correlation, rise_integral_thrust, run_case,
                       transient_ratios)
    from .tables import PAPER_TABLE_NUMBERS, PAPER_TABLES

#: Where each name of :data:`__all__` is defined.  The package imports a
#: module the first time one of its names is looked up (PEP 562), so that a
#: campaign's report and summary (:mod:`.robustness`, :mod:`.tables`) load
#: neither the analysis layer nor python-control.
_WHERE = {
    "comparison": ("Claim", "build_report", "check_claims", "discussion", "format_tables",
                   "summary_json", "write_comparison"),
    "comparison_figures": ("plot_errors", "plot_inputs", "plot_nn_estimate", "plot_tracking",
                           "write_figures"),
    "runs": ("FIGURE_NAMES", "NN_CORRELATION_MIN", "NN_SKIP", "PAPER_FIGURES",
             "SATURATION_WINDOW", "TRANSIENT_FACTOR", "TRANSIENT_WINDOW", "CaseRuns", "Events",
             "Transient", "event_times", "lumped_uncertainty", "nn_correlation",
             "rise_integral_thrust", "run_case", "transient_ratios"),
    "tables": ("PAPER_TABLE_NUMBERS", "PAPER_TABLES"),
}
_MODULE_OF = {name: module for module, names in _WHERE.items() for name in names}

__all__ = [
    "PAPER_TABLES", "PAPER_TABLE_NUMBERS", "PAPER_FIGURES", "FIGURE_NAMES",
    "TRANSIENT_WINDOW", "TRANSIENT_FACTOR", "NN_SKIP", "NN_CORRELATION_MIN",
    "SATURATION_WINDOW", "CaseRuns", "Events", "Transient", "Claim", "run_case",
    "event_times", "transient_ratios", "lumped_uncertainty", "rise_integral_thrust",
    "nn_correlation", "format_tables", "summary_json", "check_claims", "discussion",
    "plot_tracking", "plot_errors", "plot_nn_estimate", "plot_inputs", "write_figures",
    "build_report", "write_comparison",
]


def __getattr__(name: str) -> Any:
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value          # looked up once; monkeypatch and setattr see it
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
