"""``yoeo-robot run``: the whole job, from capture to arm motion, with a run record."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from yoeo_robot.cli.common import (
    CompileOpt,
    DriverConfigOpt,
    JsonOpt,
    MockArmOpt,
    RealTimeOpt,
    RunsDirOpt,
    YesOpt,
    conflict,
    given,
)
from yoeo_robot.console import console, emit_json
from yoeo_robot.errors import InputError, UsageError


def _mode(dry_run: bool, mock_arm: bool, driver_config: str | None) -> str:
    """Where the plan goes: ``dry-run``, ``mock`` (the simulated arm, also through a mock
    driver file) or ``real``; two of the three options at once are refused."""
    if mock_arm and driver_config is not None:
        raise conflict("--mock-arm", "--driver-config", "both choose the arm (give one)")
    if dry_run and (mock_arm or driver_config is not None):
        other = "--mock-arm" if mock_arm else "--driver-config"
        raise conflict("--dry-run", other, "a dry run plans and draws, and connects no arm")
    if dry_run:
        return "dry-run"
    if mock_arm:
        return "mock"
    if driver_config is not None:
        from yoeo_robot.drivers.config import load_driver_config, resolve_driver_config_path
        from yoeo_robot.errors import YoeoError

        try:
            loaded = load_driver_config(resolve_driver_config_path(driver_config))
        except YoeoError:
            return "real"  # the setup reports the bad file, before any run record
        return "mock" if loaded.type == "mock" else "real"
    raise UsageError(
        "say where the plan goes: --mock-arm (simulated arm), --driver-config FILE (a real "
        "arm) or --dry-run (plan and draw only)"
    )


_NETWORK_OPTIONS = ("model", "device", "precision", "compile", "target_prior")
_TEXT_SEGMENTER_OPTIONS = ("prompt", "text_model")


def _check_conflicts(
    ctx: typer.Context,
    *,
    mode: str,
    source: str | None,
    trials: int | None,
    seed: int,
    segmentation_method: str,
) -> None:
    """Refuse (exit 2) two options of ``run`` that cannot both take effect, before anything
    is set up or recorded. ``source`` is the option as given (None: the default)."""
    from yoeo_robot.capture.base import parse_source

    params = ctx.params
    # --yes with a mock driver file is left alone: that is a real arm's command line, tried
    for option in ("mock_arm", "dry_run"):
        if params["yes"] and params[option]:
            other = "--" + option.replace("_", "-")
            raise conflict("--yes", other, "--yes confirms moving a real arm, and there is none")
    if params["real_time"] and mode == "dry-run":
        raise conflict("--real-time", "--dry-run", "a dry run runs no arm to pace")
    if params["real_time"] and mode == "real":
        raise conflict(
            "--real-time",
            "--driver-config",
            "--real-time paces the simulated arm; a real arm always moves at true speed",
        )
    if params["sim_world_seed"] is not None and mode == "real":
        raise conflict(
            "--sim-world-seed",
            "--driver-config",
            "it picks a simulated workspace; a real arm works in the real one",
        )
    if params["world"] == "physics":
        if mode != "mock":
            other = "--dry-run" if mode == "dry-run" else "--driver-config"
            raise conflict(
                "--world physics", other, "the physics world moves the simulated arm (--mock-arm)"
            )
        if params["real_time"]:
            raise conflict(
                "--world physics", "--real-time", "the physics arm runs on simulated time"
            )
    if params["min_success"] is not None and trials is None:
        raise UsageError(
            "--min-success is for a batch: the share of its --trials that must succeed"
        )
    if trials is not None and mode == "real":
        raise conflict(
            "--trials", "--driver-config", "trials run on the simulated arm or as dry runs"
        )
    default = "realsense" if mode == "real" else "sim"
    spec = parse_source(source if source is not None else default)
    shown = f"--source {source}" if source is not None else f"--source {default} (the default)"
    if params["oracle"]:
        if spec.kind == "realsense":
            raise conflict(
                "--oracle", shown, "the oracle reads the scene's part labels; a camera has none"
            )
        for option in given(ctx, *_NETWORK_OPTIONS):
            raise conflict(
                "--oracle",
                option,
                "the oracle takes the scene's labelled parts and runs no network",
            )
    if segmentation_method != "text":
        for option in given(ctx, *_TEXT_SEGMENTER_OPTIONS):
            raise conflict(
                option,
                f"--segmenter {segmentation_method}",
                f"{option} is for the text segmenter (--segmenter text)",
            )
    if params["intrinsics"] is not None:
        is_png = spec.kind == "file" and str(spec.argument).lower().endswith(".png")
        if not is_png:
            raise conflict(
                "--intrinsics",
                shown,
                "--intrinsics is for a depth .png file; this source brings its own",
            )
    if params["world"] == "physics" and spec.kind != "sim":
        raise conflict("--world physics", shown, "the physics world is a simulated scene")
    if trials is not None:
        if spec.kind != "sim":
            raise conflict("--trials", shown, "trials are simulated scenes (--source sim)")
        if spec.argument is not None:
            raise conflict(
                "--trials",
                shown,
                "the trials' scenes are --seed, --seed + 1, ... (give the first with --seed)",
            )
    if spec.kind == "sim" and spec.argument is not None and given(ctx, "seed"):
        if int(spec.argument) != seed:
            raise conflict("--seed", shown, "both give the scene's seed")


def _check_oracle_source(source: str, oracle: bool) -> None:
    """The oracle reads part labels: a file source must be a labelled scene, said before the
    run starts (the pipeline would only find out after setting up)."""
    from yoeo_robot.capture.base import parse_source

    spec = parse_source(source)
    if not oracle or spec.kind != "file" or spec.argument is None:
        return
    path = Path(spec.argument)
    if path.suffix.lower() != ".npz":
        raise InputError(
            "perception.oracle: a point cloud or depth image has no part labels (the oracle "
            "needs a labelled scene .npz or a sim source)",
            path=path,
        )
    from yoeo_robot.scene import read_scene

    read_scene(path)  # names the missing label key when there is one


def _confirm_prompt() -> Any:
    """A yes/no prompt on the terminal, or None without one (CI, pipes)."""
    if not sys.stdin.isatty():
        return None

    def ask(prompt: str) -> bool:
        return bool(typer.confirm(prompt, default=False, err=True))

    return ask


def _fmt(values: Any, digits: int = 3) -> str:
    return "(" + ", ".join(f"{float(v):.{digits}f}" for v in values) + ")"


def status_line(head: str, report: dict[str, Any]) -> str:
    """``head: <status> at <stage>`` with the status coloured (green when ok), for rich."""
    status = report.get("status")
    colour = "green" if status == "ok" else "red"
    where = f" at {report['stopped_at']}" if report.get("stopped_at") else ""
    return f"{head}: [{colour}]{status}{where}[/{colour}]"


def print_summary(report: dict[str, Any]) -> None:
    """The human summary of one run (stderr). A failed run's status line says where it
    stopped; its reason is the one ``error:`` line that the CLI prints after it."""
    from rich.table import Table

    console.print(
        status_line(
            f"run [bold]{report.get('task')}[/bold] on {report.get('source')} "
            f"({report.get('mode')})",
            report,
        )
    )
    parts = report.get("parts")
    if parts:
        table = Table(
            "#", "class", "score", r"position \[m] (base)", r"size \[m]", title="parts found"
        )
        target = (report.get("target") or {}).get("index")
        for p in parts:
            mark = " <- target" if p["index"] == target else ""
            found = p.get("found_by", "network")
            how = "" if found == "network" else f" ({found})"
            table.add_row(
                str(p["index"]),
                p["class_name"] + how + mark,
                f"{p['score']:.2f}",
                _fmt(p["position_m"]),
                _fmt(p["extents_m"]),
            )
        console.print(table)
    target = report.get("target")
    if target:
        handle = target.get("handle_index")
        console.print(
            f"target: part {target['index']} ({target['class_name']}, score "
            f"{target['score']:.2f}) at {_fmt(target['position_m'])} m, "
            f"{target['joint_type']} joint axis {_fmt(target['joint_axis'] or (0, 0, 0), 2)}"
            + (f", grasping handle {handle}" if handle is not None else "")
        )
    plan = report.get("plan")
    if plan:
        box = plan.get("min_object_clearance_m")
        console.print(
            f"plan: {plan['duration_s']:.1f} s of motion in {len(plan['segments'])} segments, "
            f"clearance {plan['min_table_clearance_m'] * 1000:.0f} mm to the table"
            + (f", {box * 1000:.0f} mm to the object box" if box is not None else "")
        )
        for note in plan.get("notes") or ():
            console.print(f"plan note: {note}")
    execution = report.get("execution")
    if execution:
        done = sum(1 for s in execution["segments"] if s["status"] == "completed")
        console.print(f"execution: {done}/{len(plan['segments']) if plan else '?'} segments")
    check = report.get("sim_check")
    if check:
        marks = {True: "[green]passed[/green]", False: "[red]failed[/red]"}
        mark = marks.get(check["success"], "[yellow]not made[/yellow]")
        if check.get("world") == "physics":
            kind = f" ({check['category']})" if check.get("category") else ""
            console.print(f"physical check {mark}{kind}: {check['message']}")
            kinematic = report.get("kinematic_check")
            if kinematic:
                verdict = marks.get(kinematic["success"], "not made")
                console.print(f"  kinematic check of the same joint log {verdict}")
        else:
            console.print(f"sim check {mark}: {check['message']}")
    latency = report.get("capture_to_first_command_ms")
    timings = report.get("timings_ms") or {}
    shown = ", ".join(
        f"{k} {v:.0f}" for k, v in timings.items() if k not in ("execute", "pictures")
    )
    if shown:
        console.print(rf"stages \[ms]: {shown}")
    if latency is not None:
        console.print(f"capture to first motion command: {latency:.0f} ms")
    if report.get("run_dir") is not None:
        console.print(f"record: {report['run_dir']}")
    else:
        console.print("record: none (the run did not start)")


def trial_line(i: int, trials: int, report: dict[str, Any]) -> str:
    """The progress line of trial ``i`` (from 0) of a batch: ok, or the stage it failed at;
    the reasons of the failures are listed once, in :func:`print_trials`."""
    from yoeo_robot.run.trials import trial_outcome

    outcome, _ = trial_outcome(report)
    if outcome == "succeeded":
        mark = "ok"
    elif outcome == "unchecked":
        mark = "[yellow]ran, unchecked[/yellow]"
    else:
        stage = report.get("stopped_at")
        mark = f"{report.get('failure_category')}" + (f" ({stage})" if stage else "")
    latency = report.get("capture_to_first_command_ms")
    return f"trial {i + 1}/{trials} {report.get('source')}: {mark}" + (
        f" ({latency:.0f} ms to first command)" if latency is not None else ""
    )


def print_trials(summary: dict[str, Any]) -> None:
    """The human summary of a batch of trials (stderr)."""
    unchecked = summary["unchecked"]
    console.print(
        f"{summary['successes']}/{summary['trials']} trials succeeded "
        f"({summary['success_rate']:.0%})"
        + (f", {unchecked} unchecked" if unchecked else "")
        + f", {summary['failed']} failed; failures by stage: "
        + ", ".join(f"{k} {v}" for k, v in summary["failures_by_stage"].items()),
        soft_wrap=True,
    )
    physical = summary.get("physical_failures")
    if physical:
        console.print(
            "physical failures: " + ", ".join(f"{k} {v}" for k, v in physical.items()),
            soft_wrap=True,
        )
    disagree = summary.get("checks_disagree")
    if disagree is not None:
        console.print(
            f"the kinematic check disagrees with physics on {len(disagree)} trial(s)"
            + "".join(
                f"\n  {d['source']}: physics {d['physics']['success']}, kinematic "
                f"{d['kinematic']['success']} ({d['kinematic']['message']})"
                for d in disagree
            ),
            soft_wrap=True,
        )
    for why, count in summary["unchecked_reasons"].items():
        console.print(f"  unchecked ({count}): {why}", soft_wrap=True)
    for failure in summary["failures"]:
        console.print(
            f"  {failure['source']}: {failure['category']} ({failure['stage']}): "
            f"{failure['error']}",
            soft_wrap=True,
        )
    latency = summary.get("capture_to_first_command_ms")
    if latency:
        stages = ", ".join(
            f"{k} {v['median']:.0f}" for k, v in summary["stage_ms"].items() if v is not None
        )
        console.print(
            f"capture to first motion command: median {latency['median']:.0f} ms "
            rf"(p90 {latency['p90']:.0f}); stage medians \[ms]: {stages}"
        )
    console.print(f"records: {summary['batch_dir']}")


def run(
    ctx: typer.Context,
    task: Annotated[str, typer.Option("--task", help="Task name in tasks/ or a YAML path.")],
    source: Annotated[
        str | None,
        typer.Option(
            "--source",
            help="sim[:SEED] (default with --mock-arm/--dry-run), file:PATH (.npz, .ply, .pcd, "
            "depth .png), realsense[:SERIAL] (default with --driver-config).",
        ),
    ] = None,
    mock_arm: MockArmOpt = False,
    driver_config: DriverConfigOpt = None,
    dry_run: Annotated[
        bool, typer.Option("--dry-run", help="Plan and draw, never connect to an arm.")
    ] = False,
    yes: YesOpt = False,
    calibration: Annotated[
        str | None,
        typer.Option(
            "--calibration", help="Calibration file (default calibration/camera_to_base.yaml)."
        ),
    ] = None,
    model: Annotated[
        str | None, typer.Option("--model", help="Checkpoint (default: the shipped model).")
    ] = None,
    device: Annotated[str | None, typer.Option("--device", help="cpu, cuda or auto.")] = None,
    precision: Annotated[
        str | None,
        typer.Option("--precision", help="Network arithmetic: auto (default), fp32 or bf16."),
    ] = None,
    compile: CompileOpt = False,
    target_prior: Annotated[
        float | None,
        typer.Option(
            "--target-prior",
            min=0.0,
            max=5.0,
            help="Log-odds added to the task's target class before each point's class is "
            "chosen (default 0.5; 0 = the network alone).",
        ),
    ] = None,
    oracle: Annotated[
        bool,
        typer.Option(
            "--oracle",
            help="Take the parts from the scene's labels instead of the network (sim and "
            "labelled scene files): checks the stages after perception.",
        ),
    ] = False,
    segmenter: Annotated[
        str | None, typer.Option("--segmenter", help="plane (default) or text.")
    ] = None,
    prompt: Annotated[
        str | None, typer.Option("--prompt", help="What the text segmenter looks for.")
    ] = None,
    text_model: Annotated[
        str | None,
        typer.Option("--text-model", help="Folder with the text detector's weights."),
    ] = None,
    config_file: Annotated[
        Path | None,
        typer.Option(
            "--config",
            help="YAML with segmentation/perception/planning/sim/execution sections.",
        ),
    ] = None,
    intrinsics: Annotated[
        str | None, typer.Option("--intrinsics", help="Intrinsics YAML of a depth PNG source.")
    ] = None,
    tasks_dir: Annotated[
        str | None, typer.Option("--tasks-dir", help="Folder of task YAML files.")
    ] = None,
    runs_dir: RunsDirOpt = Path("runs"),
    trials: Annotated[
        int | None,
        typer.Option("--trials", min=1, help="Run this many simulated trials (sim source)."),
    ] = None,
    seed: Annotated[
        int, typer.Option("--seed", min=0, help="Scene seed (first one with --trials).")
    ] = 0,
    min_success: Annotated[
        float | None,
        typer.Option(
            "--min-success",
            min=0.0,
            max=1.0,
            metavar="RATE",
            help="With --trials: exit 0 when this share of the trials (0-1) succeeded "
            "(default: all of them). A trial succeeds only when the simulated check passed; "
            "unchecked ones (dry runs, tasks without a check) never count.",
        ),
    ] = None,
    real_time: RealTimeOpt = False,
    sim_world_seed: Annotated[
        int | None,
        typer.Option("--sim-world-seed", min=0, help="Simulated workspace (as calibrated)."),
    ] = None,
    world: Annotated[
        str | None,
        typer.Option(
            "--world",
            metavar="kinematic|physics",
            help="What the mock arm moves in: kinematic (fast; the joint log projected onto "
            "the true joint) or physics (MuJoCo arm, hand and object with a lab's errors; "
            "success is where the part's joint ends). Default: the config's sim.world.",
        ),
    ] = None,
    no_pictures: Annotated[bool, typer.Option("--no-pictures", help="Skip scene.png.")] = False,
    rerun: Annotated[
        Path | None,
        typer.Option("--rerun", help="Also log the pictures to this rerun recording (.rrd)."),
    ] = None,
    json_out: JsonOpt = False,
) -> None:
    """Capture, segment, perceive, plan and execute TASK; write runs/<UTC>_<task>/."""
    from yoeo_robot.run.config import RunConfig, load_run_config

    mode = _mode(dry_run, mock_arm, driver_config)
    if world not in (None, "kinematic", "physics"):
        raise UsageError(f"unknown --world {world!r} (valid: kinematic, physics)")
    sections = load_run_config(config_file).model_dump()
    if segmenter not in (None, "plane", "text"):
        raise UsageError(f"unknown --segmenter {segmenter!r} (valid: plane, text)")
    _check_conflicts(
        ctx,
        mode=mode,
        source=source,
        trials=trials,
        seed=seed,
        segmentation_method=segmenter or sections["segmentation"]["method"],
    )
    overrides = (
        ("perception", "model", model),
        ("perception", "device", device),
        ("perception", "precision", precision),
        ("perception", "target_prior", target_prior),
        ("perception", "compile", compile or None),
        ("perception", "oracle", oracle or None),
        ("segmentation", "method", segmenter),
        ("segmentation", "prompt", prompt),
        ("segmentation", "text_model_dir", text_model),
        ("sim", "real_time", real_time or None),
        ("sim", "world_seed", sim_world_seed),
        ("sim", "world", world),
    )
    for section, key, value in overrides:  # an option given on the command line wins
        if value is not None:
            sections[section][key] = value
    if source is None:
        source = "realsense" if mode == "real" else "sim"
    if source.strip().lower() == "sim" and trials is None:
        source = f"sim:{seed}"
    _check_oracle_source(source, bool(sections["perception"].get("oracle")))
    config = RunConfig(
        task=task,
        source=source,
        mode=mode,
        driver=driver_config,
        calibration=calibration,
        tasks_dir=tasks_dir,
        intrinsics=intrinsics,
        runs_dir=str(runs_dir),
        seed=seed,
        pictures=not no_pictures,
        rerun=None if rerun is None else str(rerun),
        assume_yes=yes,
        **sections,
    )
    if trials is not None:
        from yoeo_robot.run.trials import run_trials

        def progress(i: int, report: dict[str, Any]) -> None:
            console.print(trial_line(i, trials, report), soft_wrap=True)

        from yoeo_robot.run.trials import batch_error

        summary = run_trials(config, trials, seed, min_success=min_success, on_trial=progress)
        if json_out:
            emit_json(summary)
        else:
            print_trials(summary)
        error = batch_error(summary)
        if error is not None:
            raise error
        return

    from yoeo_robot.run.pipeline import run_task

    outcome = run_task(config, confirm=_confirm_prompt() if mode == "real" else None)
    if json_out:
        emit_json(outcome.report)
    else:
        print_summary(outcome.report)
    if outcome.error is not None:
        raise outcome.error


def register(app: typer.Typer) -> None:
    app.command("run")(run)
