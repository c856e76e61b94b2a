"""The paper's experiments (Fig. 8, 9, 10 and the slip-method comparison) over many seeds.

:func:`run_paper` runs every arm of every experiment in the SIL for each seed (in parallel worker
processes), saves each run's ``metrics.json`` and ``log.csv`` under ``DIR/runs/``, computes the
statistics from those runs, draws the figures and writes ``DIR/report.md``, ``DIR/report.html``
and ``DIR/summary.json`` — all atomically (the whole of DIR appears at once, see
:mod:`mecanav.outputs`).

Every setting is listed in the report with the reason for its value (:mod:`.experiments`). The
package's modules, one concern each: :mod:`.budget` (the single loop's rate on the paper's
hardware), :mod:`.experiments` (settings, arms, scenarios), :mod:`.runs` (the jobs),
:mod:`.summary` (summary.json), :mod:`.figures`, :mod:`.document` (tables, findings, the
report) and :mod:`.run` (:func:`run_paper`, the whole).

Statistics (:mod:`mecanav.stats`): mean and sample standard deviation over seeds; improvement
= 100 (1 - mean(improved) / mean(baseline)); its 95 % interval is a paired percentile bootstrap
over seeds (4000 resamples, fixed generator seed).
"""

from .budget import AVR_CYCLES, AVR_HZ, GYRO_SPI_S, OVERHEAD, SINGLE_LOOP_OPS, UART_FRAME_BYTES, single_loop_budget
from .document import (CI_METHOD, EXTRA_HEADER, TABLE_HEADER, arm_gains, build_report, extra_rows, table_rows,
                       text_table)
from .experiments import (SLIP_METHODS, Arm, Experiment, PaperConfig, arm_scenario, experiments, mirrored,
                          untuned_single_gains)
from .figures import figures
from .run import DEFAULT_SEEDS, run_paper, scenario_toml
from .runs import make_jobs, run_errors, run_jobs, sil_runner
from .summary import summarize, summarize_slip_methods

__all__ = [
    "AVR_CYCLES", "AVR_HZ", "GYRO_SPI_S", "OVERHEAD", "SINGLE_LOOP_OPS", "UART_FRAME_BYTES", "single_loop_budget",
    "CI_METHOD", "EXTRA_HEADER", "TABLE_HEADER", "arm_gains", "build_report", "extra_rows", "table_rows",
    "text_table", "SLIP_METHODS", "Arm", "Experiment", "PaperConfig", "arm_scenario", "experiments", "mirrored",
    "untuned_single_gains", "figures", "DEFAULT_SEEDS", "run_paper", "scenario_toml", "make_jobs", "run_errors",
    "run_jobs", "sil_runner", "summarize", "summarize_slip_methods",
]
