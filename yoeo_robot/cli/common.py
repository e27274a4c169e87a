"""Options and helpers shared by every command module."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

__all__ = [
    "CompileOpt",
    "DenseOpt",
    "DriverConfigOpt",
    "JsonOpt",
    "MockArmOpt",
    "PrecisionOpt",
    "RealTimeOpt",
    "RunsDirOpt",
    "YesOpt",
    "state",
]


class _State:
    """Global flags set by the top-level callback."""

    debug: bool = False


state = _State()

JsonOpt = Annotated[
    bool, typer.Option("--json", help="Print one JSON object on stdout (human output on stderr).")
]

# the arm options of the commands that move it (run, replay)
MockArmOpt = Annotated[bool, typer.Option("--mock-arm", help="Execute on the simulated arm.")]
DriverConfigOpt = Annotated[
    str | None,
    typer.Option("--driver-config", help="Driver YAML of a real arm (path or name)."),
]
YesOpt = Annotated[
    bool, typer.Option("--yes", help="Move a real arm without asking for confirmation.")
]
RealTimeOpt = Annotated[bool, typer.Option("--real-time", help="Run the mock arm at true speed.")]
# the network's arithmetic (perceive, eval, bench, run)
PrecisionOpt = Annotated[
    str,
    typer.Option(
        "--precision",
        help="Network arithmetic: auto (bf16 on a GPU that has it, else fp32), fp32 or bf16.",
    ),
]
DenseOpt = Annotated[
    bool,
    typer.Option(
        "--dense/--sparse",
        help="Dense: every point goes through the network, in subsets of its training "
        "point count (one pass each). Sparse: one pass on a random subset, its outputs "
        "copied to the other points (faster, finds fewer small parts).",
    ),
]
CompileOpt = Annotated[
    bool,
    typer.Option(
        "--compile",
        help="Compile the network with torch.compile (needs a C++ compiler): tens "
        "of seconds once at load, then faster calls at a fixed point count.",
    ),
]
RunsDirOpt = Annotated[Path, typer.Option("--runs-dir", help="Where run records go.")]
