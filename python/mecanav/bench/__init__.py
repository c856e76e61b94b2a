"""Benchmarks against the peers a user would pick instead: ``mecanav bench``.

Four groups, each a key of ``bench/results.json``:

``odometry``
    Odometry under slip. Every run of every benchmark scenario is simulated once by the SIL; the
    SAME logged encoder counts and gyro readings are then fed, offline, to each estimator: mecanav's
    wheels-only mode, robotpy-wpimath's ``MecanumDriveOdometry`` (least squares with the gyro's
    heading, as FRC teams use it), the paper's triplet rule and mecanav's slip identifier. The
    error of a run is the distance between the estimator's final position and the plant's true
    final position. Reported per method: ``error_m`` {mean, std (sample, ddof=1), n} and
    ``ratio_vs_wpilib`` (mean error / WPILib's mean error on the same runs); also per scenario,
    the diagnostic ``oracle-triplet`` (a perfect single-wheel namer) and the identifier's naming
    against the plant's true slip (``slip_naming``).
``tracking``
    Path following at 0.5, 1.5 and 2.0 m/s: mecanav's position controller vs WPILib's
    ``HolonomicDriveController`` fed by a ``TrapezoidProfile``-timed trajectory, both driving the
    same plant through the same RPM loops at the same rate.
``compute``
    Host time per odometry update per mode (the C bench, and through Python), next to
    robotpy-wpimath's update in the same process; callgrind instruction counts of both; AVR
    cycles from ``build/cycles.json``.
``sim``
    Plant substeps per second, SIL and PIL real-time factors.

Every timing is either a ratio to a baseline measured in the same invocation or a count that does
not depend on machine load; the table says which. Computing is kept apart from printing: the
``*_bench`` functions return plain dicts, :func:`format_table` turns them into text.

Modules, one concern each: :mod:`.estimators` (the compared odometry methods on one logged run),
:mod:`.synthetic` (runs from kinematics, for tests), :mod:`.odom` (the odometry benchmark and
its goals), :mod:`.tracking`, :mod:`.compute`, :mod:`.sim`, :mod:`.cbench` (what the C benches
and other areas wrote), :mod:`.table` (the printed table), :mod:`.pool` (worker processes) and
:mod:`.run` (all groups, the results file). The log replay itself is :mod:`mecanav.replay`, shared with the paper
reproduction. The names below are the package's public API.
"""

from ..replay import REFERENCE_GEOMETRY, OdomGeometry, OdomInputs, final_position_error, nominal_geometry
from ..result import WHEELS
from .cbench import MISSING, area_json, cycles_from_json, parse_bench_output, run_c_bench, substep_rates
from .compute import (callgrind_instructions, compute_bench, mecanav_update_ns, wpilib_callgrind_instructions,
                      wpilib_update_ns)
from .estimators import (DIAGNOSTIC_METHODS, ODOM_METHODS, SLIP_THRESHOLD_MPS, estimator, evaluate_run,
                         gyro_heading, mecanav_odometry, oracle_triplet_odometry, wpilib_odometry)
from .odom import (SCENARIO_DIR, aggregate_naming, aggregate_odometry, bench_scenarios, odometry_bench,
                   odometry_goals, sil_runner, slip_naming)
from .run import machine_info, run_all, write_results
from .sim import pil_rtf, sim_bench
from .synthetic import synthetic_log, synthetic_runner
from .table import format_table
from .tracking import (TRACKING_A_MAX_MPS2, TRACKING_ROUTES, TRACKING_SPEEDS_MPS, TRACKING_TOLERANCE_M,
                       settle_time, tracking_bench, tracking_run, wpilib_follower)

__all__ = [
    "REFERENCE_GEOMETRY", "OdomGeometry", "OdomInputs", "final_position_error", "nominal_geometry", "WHEELS",
    "MISSING", "area_json", "cycles_from_json", "parse_bench_output", "run_c_bench", "substep_rates",
    "callgrind_instructions", "compute_bench", "mecanav_update_ns", "wpilib_callgrind_instructions",
    "wpilib_update_ns", "DIAGNOSTIC_METHODS", "ODOM_METHODS", "SLIP_THRESHOLD_MPS", "estimator", "evaluate_run",
    "gyro_heading", "mecanav_odometry", "oracle_triplet_odometry", "wpilib_odometry", "SCENARIO_DIR",
    "aggregate_naming", "aggregate_odometry", "bench_scenarios", "odometry_bench", "odometry_goals", "sil_runner",
    "slip_naming", "machine_info", "run_all", "write_results", "pil_rtf", "sim_bench", "synthetic_log",
    "synthetic_runner", "format_table", "TRACKING_A_MAX_MPS2", "TRACKING_ROUTES", "TRACKING_SPEEDS_MPS",
    "TRACKING_TOLERANCE_M", "settle_time", "tracking_bench", "tracking_run", "wpilib_follower",
]
