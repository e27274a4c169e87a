"""The driver benchmark runs end to end (short, in real time) and reports every figure."""

from __future__ import annotations

import numpy as np
from driver_helpers import HOME_DEG, j2n6s300_fk, mock_config

from yoeo_robot.drivers.bench import bench_driver


def test_bench_reports_jitter_tracking_and_stop():
    result = bench_driver(
        # real time on a shared test machine: a watchdog with a wide margin (the YAML's is
        # 50 ms); the test checks the report, the benchmark measures the timing
        mock_config(safety=dict(watchdog_ms=500.0)),
        trajectory_s=1.0,
        stop_after_s=0.3,
        move_deg=[5.0, -5.0, 5.0, 5.0, -5.0, 5.0],
        fk=j2n6s300_fk,
        home_q=np.deg2rad(HOME_DEG),
    )
    assert result["clock"] == "real" and result["period_ms"] == 10.0
    jitter = result["jitter_ms"]
    # about 100 cycles of 10 ms in the 1 s plan; a loaded machine overruns some of them
    assert jitter["cycles"] >= 20
    assert 0 <= jitter["lateness_p50"] <= jitter["lateness_p99"] <= jitter["lateness_max"]
    tracking = result["tracking"]
    assert tracking["status"] == "completed"
    assert len(tracking["error_at_end_of_plan_deg"]) == 6
    stop = result["stop"]
    assert stop["status"] == "stopped"
    assert stop["nonzero_commands_after_stop"] == 0
    assert stop["latency_cycles"] >= 0 and stop["arm_at_rest_ms"] > 0
