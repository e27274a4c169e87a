"""``yoeo-robot replay RUN_DIR``: execute a recorded plan again after re-checking its safety."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from yoeo_robot.cli.common import (
    DriverConfigOpt,
    JsonOpt,
    MockArmOpt,
    RealTimeOpt,
    RunsDirOpt,
    YesOpt,
)
from yoeo_robot.console import console, emit_json
from yoeo_robot.errors import UsageError


def replay(
    run_dir: Annotated[Path, typer.Argument(help="A run record folder (runs/<UTC>_<task>/).")],
    mock_arm: MockArmOpt = False,
    driver_config: DriverConfigOpt = None,
    yes: YesOpt = False,
    real_time: RealTimeOpt = False,
    runs_dir: RunsDirOpt = Path("runs"),
    world: Annotated[
        str | None,
        typer.Option(
            "--world",
            metavar="physics",
            help="physics: replay a simulated run on the simulated arm in the physics world "
            "of its own scene (a kinematic-world record: with no lab errors), judged by it",
        ),
    ] = None,
    json_out: JsonOpt = False,
) -> None:
    """Re-check the recorded plan against the arm's current state and limits, then run it.

    The trajectory executed is the record's plan/trajectory.npz; plan/trajectory.csv is a
    copy for reading (editing it changes nothing), and a record whose CSV disagrees with the
    npz, or that has a damaged file, is refused (exit 3). A record cut short (its run was
    killed) is replayed when its plan is whole, and what it misses is said.
    """
    from yoeo_robot.cli.run import _confirm_prompt, status_line
    from yoeo_robot.run.replay import replay_run

    if mock_arm == (driver_config is not None):
        raise UsageError("give exactly one of --mock-arm or --driver-config FILE")
    if world is not None and world not in ("physics", "kinematic"):
        raise UsageError(f"--world takes physics or kinematic, got {world!r}")
    if world == "physics" and not mock_arm:
        raise UsageError("--world physics replays on the simulated arm: add --mock-arm")
    if world == "physics" and real_time:
        raise UsageError("--world physics runs on simulated time; drop --real-time")
    outcome = replay_run(
        run_dir,
        driver=driver_config or "mock",
        real_time=real_time,
        assume_yes=yes,
        runs_dir=runs_dir,
        confirm=None if mock_arm else _confirm_prompt(),
        world=None if world == "kinematic" else world,
    )
    report = outcome.report
    if json_out:
        emit_json(report)
    else:
        console.print(
            status_line(f"replay of {report['replay_of']} ({report.get('mode', '?')})", report)
        )
        replayed = report.get("replayed_record")
        if replayed and (not replayed["complete"] or replayed["missing"] or replayed["damaged"]):
            console.print(replayed["summary"], soft_wrap=True)
        source = report.get("plan_source")
        if source:
            csv_note = "its CSV copy matches" if source["csv"] == "matches" else "no CSV copy"
            console.print(f"trajectory executed: {source['trajectory']} ({csv_note})")
        safety = report.get("safety")
        if safety:
            console.print(
                f"re-checked {safety['moves_checked']} moves ({safety['samples']} samples) "
                "against the current arm state, limits and the recorded obstacles"
            )
        check = report.get("sim_check")
        if check and check.get("world") == "physics":
            verdict = "passed" if check.get("success") else f"failed ({check.get('category')})"
            console.print(f"physical check {verdict}: {check.get('message')}", soft_wrap=True)
        if report.get("error"):
            console.print(f"stopped: {report['error']}", soft_wrap=True)
        if report.get("run_dir"):
            console.print(f"record: {report['run_dir']}")
    if outcome.error is not None:
        raise outcome.error


def register(app: typer.Typer) -> None:
    app.command("replay")(replay)
