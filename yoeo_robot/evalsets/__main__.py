"""``python -m yoeo_robot.evalsets --out DIR --objects N --views V --seed S
[--sources procedural,kitchen,robosuite,metaworld]``.

Writes the evaluation family's dataset (``DIR/val``, ``DIR/test``, ``DIR/index.json``);
human output on stderr, with ``--json`` one JSON object (the index and the time) on
stdout. Exit 0 on success, 2 for a bad argument or a source whose package is not
installed (one line saying which and how to install it), 3 for an invalid value.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m yoeo_robot.evalsets",
        description="Generate the evaluation-only scene family (never train on it).",
    )
    p.add_argument("--out", required=True, help="dataset folder (val/, test/, index.json)")
    p.add_argument("--objects", type=int, default=60, help="number of objects (default 60)")
    p.add_argument("--views", type=int, default=2, help="views per object (default 2)")
    p.add_argument("--seed", type=int, default=0, help="dataset seed: same seed, same bytes")
    p.add_argument("--points", type=int, default=16384, help="points per view (default 16384)")
    p.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    p.add_argument(
        "--sources",
        default="procedural",
        help="comma-separated object sources: procedural (this family's builders), kitchen "
        "(gymnasium-robotics), robosuite, metaworld; the last three read the MuJoCo models "
        "of that optional package (default procedural)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from contextlib import nullcontext

    from yoeo_robot.console import console, emit_json, progress, stdout_reserved_for_json
    from yoeo_robot.errors import UsageError, YoeoError
    from yoeo_robot.evalsets.dataset import EvalSetConfig, generate_evalset
    from yoeo_robot.evalsets.mujoco_geoms import MissingModelPackage

    sources = tuple(s.strip() for s in args.sources.split(",") if s.strip())
    try:
        config = EvalSetConfig(
            args.objects, args.views, args.seed, n_points=args.points, sources=sources
        )
    except (MissingModelPackage, UsageError) as exc:
        print(f"error: {exc.one_line()}", file=sys.stderr)  # one line, never wrapped
        return 2
    except YoeoError as exc:
        console.print(f"error: {exc}")
        return 3
    with stdout_reserved_for_json() if args.json else nullcontext():
        with progress("evalsets") as bar:
            task = bar.add_task("evalsets", total=config.objects * config.views)
            result = generate_evalset(
                config, args.out, workers=args.workers, on_object=lambda n: bar.advance(task, n)
            )
        totals = result.index["totals"]
        console.print(
            f"wrote {totals['views']} view(s) of {totals['objects']} object(s) to {args.out} "
            f"in {result.seconds:.1f} s; index {result.index_path}"
        )
        for split in ("val", "test"):
            info = result.index["splits"][split]
            console.print(f"  {split}: {info['objects']} objects, {info['views']} views")
        if args.json:
            emit_json(
                {"index_path": str(result.index_path), "seconds": result.seconds, **result.index}
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
