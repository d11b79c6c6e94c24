"""The paper's published metric tables (Tables 2-5), as printed.

Kept apart from :mod:`erectctl.reports.runs` (which re-exports them) so that
what compares against them without simulating, such as a campaign's
summary, imports no analysis or python-control.

Layer: reports.  Imports nothing of the package.
"""

__all__ = ["PAPER_TABLES", "PAPER_TABLE_NUMBERS"]

#: The paper's Tables 2-5: (case, "tracking" | "sync") -> controller -> (M_e, mu, sigma),
#: as printed (no units are given; we read tracking in [deg] and sync in [mm]).
PAPER_TABLES = {
    (1, "tracking"): {"RISE-NN-TAS": (0.0741, 0.0042, 0.0066),
                      "RISE-TAS": (0.0924, 0.0338, 0.0230),
                      "RFC-TAS": (0.1509, 0.0433, 0.0323),
                      "PID-CC": (1.0644, 0.2302, 0.2552)},
    (1, "sync"): {"RISE-NN-TAS": (0.0083, 0.0055, 0.0018),
                  "RISE-TAS": (0.0087, 0.0058, 0.0020),
                  "RFC-TAS": (0.0089, 0.0060, 0.0023),
                  "PID-CC": (0.0147, 0.0033, 0.0038)},
    (2, "tracking"): {"RISE-NN-TAS": (0.0760, 0.0059, 0.0099),
                      "RISE-TAS": (0.1026, 0.0372, 0.0261),
                      "RFC-TAS": (0.1525, 0.0482, 0.0369),
                      "PID-CC": (1.7179, 0.4394, 0.4540)},
    (2, "sync"): {"RISE-NN-TAS": (0.0084, 0.0056, 0.0019),
                  "RISE-TAS": (0.0087, 0.0059, 0.0022),
                  "RFC-TAS": (0.0089, 0.0062, 0.0026),
                  "PID-CC": (0.0152, 0.0048, 0.0042)},
}

#: Number of the paper's table for each (case, kind).
PAPER_TABLE_NUMBERS = {(1, "tracking"): 2, (1, "sync"): 3, (2, "tracking"): 4, (2, "sync"): 5}
