"""``yoeo-robot calibrate``: eye-to-hand camera calibration, and ``calibrate board``."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from yoeo_robot.cli.common import HELP_SETTINGS, JsonOpt, conflict, given
from yoeo_robot.console import console, emit_json
from yoeo_robot.errors import UsageError

calibrate_app = typer.Typer(
    help=(
        "Calibrate the tripod camera to the arm's base (eye-to-hand, ChArUco board on the "
        "gripper): collect views, solve, write calibration/camera_to_base.yaml."
    ),
    invoke_without_command=True,
    no_args_is_help=False,
    **HELP_SETTINGS,
)

BoardOpt = Annotated[
    str,
    typer.Option("--board", help="Board YAML (path, or a name in calibration/)."),
]
CalibrationDirOpt = Annotated[
    Path | None,
    typer.Option("--calibration-dir", help="Folder of calibration files (default: search order)."),
]


def _teach_prompt(index: int) -> bool:
    console.print(
        f"move the arm to pose {index + 1} (board facing the camera), then press Enter; "
        "type q and Enter to finish"
    )
    line = sys.stdin.readline()
    return bool(line) and line.strip().lower() not in ("q", "quit", "done")


def _print_outcome(outcome) -> None:
    from rich.table import Table

    c = outcome.calibration
    rows = {r["index"]: r for r in c.sample_residuals}
    table = Table(title="samples (board-on-tool spread and leave-one-out influence)")
    for name in ("#", "pose", "corners", "reproj px", "dev mm", "dev deg", "infl mm", "flag"):
        table.add_column(name, justify="right")
    for s in outcome.sample_set.samples:
        r = rows.get(s.index)
        if r is None:
            why = "dropped" if s.index in c.dropped else (s.detection.reason or "")
            table.add_row(str(s.index), s.name, str(s.detection.n_corners), "-", "-", "-", "-", why)
            continue
        table.add_row(
            str(s.index),
            s.name,
            str(s.detection.n_corners),
            f"{s.detection.reprojection_rms_px:.3f}",
            f"{r['translation_mm']:.3f}",
            f"{r['rotation_deg']:.4f}",
            "-" if r["influence_mm"] is None else f"{r['influence_mm']:.3f}",
            "outlier" if r["flagged"] else "",
        )
    console.print(table)
    for name, reason in outcome.sample_set.skipped:
        console.print(f"skipped {name}: {reason}")
    if outcome.result.flagged:
        console.print(
            f"[yellow]outliers:[/yellow] samples {outcome.result.flagged} "
            "(drop the worst with --drop K)"
        )
    if outcome.methods is not None:
        methods = Table(title="methods on the same samples")
        for name in ("method", "error mm", "error deg", "residual mm", "residual deg", "ms"):
            methods.add_column(name, justify="right")
        for m in outcome.methods:
            methods.add_row(
                m.method,
                "-" if m.error_mm is None else f"{m.error_mm:.3f}",
                "-" if m.error_deg is None else f"{m.error_deg:.4f}",
                f"{m.residual_mm:.3f}",
                f"{m.residual_deg:.4f}",
                f"{m.solve_ms:.2f}",
            )
        console.print(methods)
    if c.intrinsics is not None:
        console.print(c.intrinsics.describe(), soft_wrap=True)
    if c.joint_offsets is not None:
        console.print(c.joint_offsets.describe(), soft_wrap=True)
    console.print(
        f"method {c.method}, {c.samples} samples: residual {c.residual_mm:.3f} mm / "
        f"{c.residual_deg:.4f} deg"
    )
    if c.simulation is not None:
        _print_simulation(c.simulation)
    console.print(f"samples: {outcome.samples_dir}")
    if outcome.replaced is not None:
        console.print(outcome.replaced.describe(outcome.path), soft_wrap=True)
        console.print(f"wrote {outcome.path}")
    else:
        console.print(f"wrote {outcome.path} (new)")
    if outcome.removed_samples:
        n = len(outcome.removed_samples)
        console.print(
            f"removed {n} older sample folder{'s' if n > 1 else ''} "
            f"({', '.join(p.name for p in outcome.removed_samples)}); --keep-samples N "
            "keeps more",
            soft_wrap=True,
        )


def _print_simulation(sim: dict) -> None:
    """The errors against the simulated truth (and, with the hand-eye's, what the joint
    offsets changed)."""
    line = (
        f"error against the simulated truth: {sim['error_mm']:.3f} mm / {sim['error_deg']:.4f} deg"
    )
    if "hand_eye_error_mm" in sim:
        line += (
            f" (hand-eye alone {sim['hand_eye_error_mm']:.3f} mm / "
            f"{sim['hand_eye_error_deg']:.4f} deg)"
        )
    console.print(line, soft_wrap=True)
    if "model_frame_error_mm" in sim:
        line = (
            f"in the robot model's base frame (joint 1's zero and the shoulder height, which no "
            f"calibration sees, moved into the truth): {sim['model_frame_error_mm']:.3f} mm / "
            f"{sim['model_frame_error_deg']:.4f} deg"
        )
        if "hand_eye_model_frame_error_mm" in sim:
            line += (
                f" (hand-eye alone {sim['hand_eye_model_frame_error_mm']:.3f} mm / "
                f"{sim['hand_eye_model_frame_error_deg']:.4f} deg)"
            )
        console.print(line, soft_wrap=True)
    if "true_joint_offsets_deg" in sim:
        true = ", ".join(f"j{k + 1} {v:+.3f}" for k, v in enumerate(sim["true_joint_offsets_deg"]))
        console.print(f"true joint zero offsets (deg): {true}", soft_wrap=True)


# what --from-samples leaves out (it solves again from saved samples: no arm, no camera,
# the samples' own board) and what --check leaves out (it measures a calibration, solves none)
_OFFLINE_EXCLUDES = (
    "mock_arm", "driver_config", "camera", "board", "poses", "teach", "count", "samples_dir",
    "check", "calibration", "settle_s", "seed", "keep_samples", "world",
)  # fmt: skip
_CHECK_EXCLUDES = (
    "teach", "method", "drop", "samples_dir", "compare_methods", "keep_samples", "intrinsics",
    "joint_offsets",
)  # fmt: skip


def _check_conflicts(ctx: typer.Context) -> None:
    """Refuse (exit 2) two options of ``calibrate`` that cannot both take effect."""
    if ctx.params["mock_arm"] and ctx.params["driver_config"] is not None:
        raise conflict("--mock-arm", "--driver-config", "both choose the arm (give one)")
    if ctx.params["from_samples"] is not None:
        for option in given(ctx, *_OFFLINE_EXCLUDES):
            raise conflict(
                "--from-samples", option, "it solves again from saved samples, with no arm"
            )
    if ctx.params["check"]:
        for option in given(ctx, *_CHECK_EXCLUDES):
            raise conflict(
                "--check", option, "--check measures a calibration at poses and solves none"
            )
    elif ctx.params["calibration"] is not None:
        raise UsageError(
            "--calibration names the file that --check measures: give it with --check "
            "(the file a calibration writes is --out)"
        )
    if ctx.params["samples_dir"] is not None and given(ctx, "keep_samples"):
        raise conflict(
            "--samples-dir",
            "--keep-samples",
            "--keep-samples thins out the folders calibrate makes under calibration/samples/, "
            "and a folder you name is never deleted",
        )
    if ctx.params["teach"]:
        for option in given(ctx, "poses", "count"):
            raise conflict("--teach", option, "in teach mode you pose the arm, and end with q")


def calibrate(
    ctx: typer.Context,
    mock_arm: Annotated[
        bool, typer.Option("--mock-arm", help="Use the simulated arm and tripod camera.")
    ] = False,
    driver_config: Annotated[
        str | None,
        typer.Option("--driver-config", help="Driver YAML of the arm (path or name in drivers/)."),
    ] = None,
    camera: Annotated[
        str | None,
        typer.Option(
            "--camera",
            help="sim (default with --mock-arm), realsense or realsense:SERIAL.",
        ),
    ] = None,
    board: BoardOpt = "board",
    calibration_dir: CalibrationDirOpt = None,
    poses: Annotated[
        Path | None,
        typer.Option("--poses", help="Poses YAML (default: poses.yaml of calibration/)."),
    ] = None,
    teach: Annotated[
        bool,
        typer.Option("--teach", help="Move the arm by hand; press Enter at each pose."),
    ] = False,
    count: Annotated[
        int | None,
        typer.Option("--count", min=3, help="Number of poses (default: the poses file's)."),
    ] = None,
    method: Annotated[
        str | None,
        typer.Option(
            "--method",
            help="Hand-eye method: tsai, park, horaud, andreff, daniilidis, shah, li.",
        ),
    ] = None,
    drop: Annotated[
        int, typer.Option("--drop", min=0, help="Leave out the K worst samples and solve again.")
    ] = 0,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Calibration file (default calibration/camera_to_base.yaml)."),
    ] = None,
    samples_dir: Annotated[
        Path | None,
        typer.Option(
            "--samples-dir",
            help="Save the samples here (default: a new folder in samples/ next to --out).",
        ),
    ] = None,
    keep_samples: Annotated[
        int,
        typer.Option(
            "--keep-samples",
            min=1,
            metavar="N",
            help="Keep the newest N sample folders in samples/ next to --out, this one "
            "included; older ones are deleted after a successful solve.",
        ),
    ] = 3,  # calibration.session.KEEP_SAMPLE_SETS (not imported: it loads numpy)
    from_samples: Annotated[
        Path | None,
        typer.Option("--from-samples", help="Recompute offline from a saved samples folder."),
    ] = None,
    check: Annotated[
        bool,
        typer.Option(
            "--check", help="Visit a few poses and report an existing calibration's error."
        ),
    ] = False,
    calibration: Annotated[
        Path | None,
        typer.Option("--calibration", help="With --check: the calibration file (default --out)."),
    ] = None,
    compare_methods: Annotated[
        bool,
        typer.Option("--compare-methods", help="Also solve with every method and report them."),
    ] = False,
    intrinsics: Annotated[
        str,
        typer.Option(
            "--intrinsics",
            help="solve: solve the colour intrinsics from the board views (the camera's "
            "nominal ones when the views do not constrain them); nominal: use the "
            "camera's reported ones.",
        ),
    ] = "solve",  # calibration.intrinsics.DEFAULT_INTRINSICS_MODE (not imported: numpy)
    joint_offsets: Annotated[
        str,
        typer.Option(
            "--joint-offsets",
            help="solve: refine the encoder zero offsets of joints 2-5 and the link lengths "
            "with the camera pose from every board corner (the plain hand-eye when the "
            "views do not constrain them); off: the plain hand-eye.",
        ),
    ] = "solve",  # calibration.joint_offsets.DEFAULT_JOINT_OFFSETS_MODE (not imported)
    settle_s: Annotated[
        float, typer.Option("--settle-s", min=0.0, help="Wait after each move, in seconds.")
    ] = 0.5,
    seed: Annotated[int, typer.Option("--seed", help="Simulated world and image noise.")] = 0,
    world: Annotated[
        str,
        typer.Option(
            "--world",
            help="With --mock-arm: kinematic (the exact simulated world) or physics (a "
            "MuJoCo arm and a lab's errors: encoders, link lengths, camera intrinsics).",
        ),
    ] = "kinematic",
    json_out: JsonOpt = False,
) -> None:
    """Collect views of the board on the gripper, solve eye-to-hand, write the calibration."""
    if ctx.invoked_subcommand is not None:
        return
    _check_conflicts(ctx)
    from dataclasses import replace

    from yoeo_robot.calibration.board import load_board
    from yoeo_robot.calibration.collect import CollectConfig
    from yoeo_robot.calibration.poses import default_poses, load_poses
    from yoeo_robot.calibration.session import (
        calibrate as run_calibration,
    )
    from yoeo_robot.calibration.session import (
        check as run_check,
    )
    from yoeo_robot.calibration.session import (
        default_output_path,
        open_rig,
        recompute,
    )
    from yoeo_robot.calibration.solve import DEFAULT_METHOD, METHODS

    method = method or DEFAULT_METHOD
    if method not in METHODS:
        raise UsageError(f"unknown --method {method!r} (valid: {', '.join(METHODS)})")
    from yoeo_robot.calibration.intrinsics import INTRINSICS_MODES

    if intrinsics not in INTRINSICS_MODES:
        raise UsageError(
            f"unknown --intrinsics {intrinsics!r} (valid: {', '.join(INTRINSICS_MODES)})"
        )
    from yoeo_robot.calibration.joint_offsets import JOINT_OFFSETS_MODES

    if joint_offsets not in JOINT_OFFSETS_MODES:
        raise UsageError(
            f"unknown --joint-offsets {joint_offsets!r} (valid: {', '.join(JOINT_OFFSETS_MODES)})"
        )
    out_path = out or default_output_path(calibration_dir)
    config = CollectConfig(settle_s=settle_s)
    report = (lambda text: None) if json_out else console.print

    if from_samples is not None:
        outcome = recompute(
            from_samples,
            out_path=out_path,
            method=method,
            drop=drop,
            compare=compare_methods,
            intrinsics=intrinsics,
            joint_offsets=joint_offsets,
        )
        if json_out:
            emit_json(outcome.to_json())
        else:
            _print_outcome(outcome)
        return

    board_def = load_board(board, calibration_dir)
    if teach:
        targets = None
    elif poses is not None:
        targets = load_poses(poses, board_def, count=count)
    else:
        targets = default_poses(board_def, calibration_dir, count=count)

    with open_rig(
        mock_arm=mock_arm,
        driver_config=driver_config,
        camera_spec=camera,
        board=board_def,
        seed=seed,
        world=world,
    ) as rig:
        if check:
            if count is None and poses is None:
                # a few poses spread over the default set
                step = max(1, len(targets) // 5)
                targets = [replace(t, name=f"check {t.name}") for t in targets[::step][:5]]
            path = calibration or out_path
            found, result = run_check(
                rig, board_def, path, targets=targets, config=config, report=report
            )
            if json_out:
                emit_json({"path": str(path), "method": found.method, **result.to_dict()})
                return
            console.print(
                f"{path}: board predicted within {result.mean_mm:.2f} mm (max "
                f"{result.max_mm:.2f}) / {result.mean_deg:.3f} deg (max {result.max_deg:.3f}), "
                f"corners {result.mean_px:.2f} px (max {result.max_px:.2f}) over "
                f"{sum(v.ok for v in result.views)} views"
            )
            if result.truth_error_mm is not None:
                console.print(
                    f"error against the simulated truth: {result.truth_error_mm:.3f} mm / "
                    f"{result.truth_error_deg:.4f} deg"
                )
            return
        outcome = run_calibration(
            rig,
            board_def,
            targets=targets,
            teach_prompt=_teach_prompt if teach else None,
            out_path=out_path,
            samples_dir=samples_dir,
            method=method,
            drop=drop,
            compare=compare_methods,
            config=config,
            report=report,
            keep_samples=keep_samples,
            intrinsics=intrinsics,
            joint_offsets=joint_offsets,
        )
    if json_out:
        emit_json(outcome.to_json())
    else:
        _print_outcome(outcome)


def board_image(
    out: Annotated[Path, typer.Option("--out", help="board.png or board.pdf")],
    board: BoardOpt = "board",
    calibration_dir: CalibrationDirOpt = None,
    dpi: Annotated[float, typer.Option("--dpi", min=50.0, help="Print resolution.")] = 300.0,
    json_out: JsonOpt = False,
) -> None:
    """Render the board as a printable file at true scale (print at 100 %)."""
    from yoeo_robot.calibration.board import load_board, write_board_image

    board_def = load_board(board, calibration_dir)
    path = write_board_image(board_def, out, dpi=dpi)
    w, h = board_def.plate_size_m
    if json_out:
        emit_json({"path": str(path), "width_m": w, "height_m": h, "dpi": dpi})
        return
    console.print(
        f"wrote {path}: {w * 1000:.0f} x {h * 1000:.0f} mm, squares of "
        f"{board_def.square_length_m * 1000:.1f} mm (print at 100 % and measure one)"
    )


def register(app: typer.Typer) -> None:
    calibrate_app.callback()(calibrate)
    calibrate_app.command("board")(board_image)
    app.add_typer(calibrate_app, name="calibrate")
