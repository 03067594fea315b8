"""Layer 5: closed-loop runs of the sequence on the simulator, their reports and plots."""

from breaker.runs.report import REPORT_KEYS, build_report
from breaker.runs.scenario import RunRecord, run_target

__all__ = ["REPORT_KEYS", "RunRecord", "build_report", "run_target"]
