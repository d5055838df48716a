"""The study's findings, each computed from the results by a fixed rule written out in RULES.

One module per kind of finding: rules.py (RULES, the verdict words, significance), text.py (how
numbers are written), loss_map.py (the loss map and best against best, seed 2009), loss.py
(tolerance at the tuned gains and A-CMOMMT, seed 2010), bursts.py, latency.py (latency x
memory), radio.py, checks.py (density estimates, deaf checks, the same runs) and in_short.py
(the headline). Every name report.py, figures.py and the tests use is importable from here.
"""

from experiments.study.findings.bursts import burst_curve, burst_findings
from experiments.study.findings.checks import check_findings, density_findings, duplicate_lines
from experiments.study.findings.in_short import in_short
from experiments.study.findings.latency import _label, latency_findings, memory_settings
from experiments.study.findings.loss import acmommt_lines, loss_findings, tolerance
from experiments.study.findings.loss_map import _map_at, lead_lost, lossbest_findings, lossmap_findings, map_cells
from experiments.study.findings.radio import RADIO_VARIANTS, radio_findings, radio_point
from experiments.study.findings.rules import RULES, WORDS, significant
from experiments.study.findings.text import _cell

__all__ = [
    "RADIO_VARIANTS", "RULES", "WORDS", "_cell", "_label", "_map_at", "acmommt_lines", "burst_curve",
    "burst_findings", "check_findings", "density_findings", "duplicate_lines", "in_short", "latency_findings",
    "lead_lost", "loss_findings", "lossbest_findings", "lossmap_findings", "map_cells", "memory_settings",
    "radio_findings", "radio_point", "significant", "tolerance",
]
