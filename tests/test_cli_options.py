"""Options that cannot both take effect: exit 2 with one line naming both, before any work
(no run record, no arm, no file written)."""

from __future__ import annotations

import pytest

from yoeo_robot.cli import app as app_module

RUN = ("run", "--task", "drawer")

# (command line, the two options the error line must name)
CONFLICTS = [
    # run: where the plan goes
    ((*RUN, "--mock-arm", "--dry-run"), ("--dry-run", "--mock-arm")),
    ((*RUN, "--mock-arm", "--driver-config", "mock"), ("--mock-arm", "--driver-config")),
    ((*RUN, "--dry-run", "--driver-config", "mock"), ("--dry-run", "--driver-config")),
    ((*RUN, "--dry-run", "--yes"), ("--yes", "--dry-run")),
    ((*RUN, "--mock-arm", "--yes"), ("--yes", "--mock-arm")),
    ((*RUN, "--dry-run", "--real-time"), ("--real-time", "--dry-run")),
    ((*RUN, "--driver-config", "kinova_usb", "--real-time"), ("--real-time", "--driver-config")),
    (
        (*RUN, "--driver-config", "kinova_usb", "--sim-world-seed", "1"),
        ("--sim-world-seed", "--driver-config"),
    ),
    ((*RUN, "--driver-config", "kinova_usb", "--trials", "2"), ("--trials", "--driver-config")),
    # run: the source, the oracle, the segmenter
    ((*RUN, "--mock-arm", "--oracle", "--source", "realsense"), ("--oracle", "--source realsense")),
    ((*RUN, "--driver-config", "kinova_usb", "--oracle"), ("--oracle", "--source realsense")),
    ((*RUN, "--mock-arm", "--oracle", "--model", "m.pt"), ("--oracle", "--model")),
    ((*RUN, "--mock-arm", "--oracle", "--compile"), ("--oracle", "--compile")),
    ((*RUN, "--mock-arm", "--oracle", "--target-prior", "1"), ("--oracle", "--target-prior")),
    ((*RUN, "--mock-arm", "--prompt", "cabinet"), ("--prompt", "--segmenter plane")),
    (
        (*RUN, "--mock-arm", "--segmenter", "plane", "--text-model", "weights"),
        ("--text-model", "--segmenter plane"),
    ),
    ((*RUN, "--mock-arm", "--intrinsics", "k.yaml"), ("--intrinsics", "--source sim")),
    (
        (*RUN, "--dry-run", "--intrinsics", "k.yaml", "--source", "file:view.ply"),
        ("--intrinsics", "--source file:view.ply"),
    ),
    (
        (*RUN, "--mock-arm", "--trials", "2", "--source", "file:view.npz"),
        ("--trials", "--source file:view.npz"),
    ),
    ((*RUN, "--mock-arm", "--trials", "2", "--source", "sim:4"), ("--trials", "--source sim:4")),
    ((*RUN, "--mock-arm", "--source", "sim:3", "--seed", "5"), ("--seed", "--source sim:3")),
    # arm
    (("arm", "status", "--mock-arm", "--driver-config", "mock"), ("--mock-arm", "--driver-config")),
    (
        ("arm", "close", "--mock-arm", "--mode", "force", "--closure", "0.5"),
        ("--closure", "--mode force"),
    ),
    # calibrate
    (("calibrate", "--mock-arm", "--driver-config", "mock"), ("--mock-arm", "--driver-config")),
    (("calibrate", "--from-samples", "s", "--mock-arm"), ("--from-samples", "--mock-arm")),
    (("calibrate", "--from-samples", "s", "--check"), ("--from-samples", "--check")),
    (("calibrate", "--from-samples", "s", "--seed", "0"), ("--from-samples", "--seed")),
    (("calibrate", "--mock-arm", "--check", "--drop", "1"), ("--check", "--drop")),
    (("calibrate", "--mock-arm", "--check", "--compare-methods"), ("--check", "--compare-methods")),
    (("calibrate", "--mock-arm", "--check", "--teach"), ("--check", "--teach")),
    (("calibrate", "--mock-arm", "--teach", "--poses", "p.yaml"), ("--teach", "--poses")),
    (("calibrate", "--mock-arm", "--teach", "--count", "5"), ("--teach", "--count")),
    (("calibrate", "--mock-arm", "--calibration", "c.yaml"), ("--calibration", "--check")),
    # bench
    (("bench", "--driver", "mock", "--planning"), ("--driver", "--planning")),
    (("bench", "--planning", "--points", "2048"), ("--planning", "--points")),
    (("bench", "--driver", "mock", "--sparse"), ("--driver", "--sparse")),
    (("bench", "--driver", "mock", "--plan-runs", "2"), ("--driver", "--plan-runs")),
    (("bench", "--ik-poses", "10"), ("--ik-poses", "--planning")),
    # synth, train
    (("synth", "--samples", "d", "--out", "o"), ("--samples", "--out")),
    (("synth", "--samples", "d", "--objects", "3"), ("--samples", "--objects")),
    (("synth", "--out", "o", "--merge", "--views", "2"), ("--merge", "--views")),
    (("synth", "--out", "o", "--merge", "--sensor", "stereo"), ("--merge", "--sensor")),
    (("synth", "--out", "o", "--no-noise", "--sensor", "stereo"), ("--no-noise", "--sensor")),
    (
        ("train", "--data", "d", "--out", "o.pt", "--resume", "o.last.pt", "--init", "b.pt"),
        ("--resume", "--init"),
    ),
]


def _run(monkeypatch, capsys, tmp_path, args) -> tuple[int, str]:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as info:
        app_module.main(list(args))
    return info.value.code, capsys.readouterr().err


@pytest.mark.parametrize(("args", "names"), CONFLICTS, ids=[" ".join(a) for a, _ in CONFLICTS])
def test_conflicting_options_exit_2_naming_both(monkeypatch, capsys, tmp_path, args, names):
    code, err = _run(monkeypatch, capsys, tmp_path, args)
    errors = [line for line in err.splitlines() if line.startswith("error: ")]
    assert code == 2, err
    assert len(errors) == 1 and len(err.strip().splitlines()) == 1, err
    for name in names:
        assert name in errors[0], errors[0]
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # no run record, no samples, nothing written


def test_an_option_at_its_default_value_is_no_conflict(monkeypatch, capsys, tmp_path):
    # --from-samples with the options it uses: past the option checks, to the missing folder
    args = ("calibrate", "--from-samples", "missing", "--method", "park", "--drop", "1")
    code, err = _run(monkeypatch, capsys, tmp_path, args)
    assert code == 3, err
    assert "cannot be used together" not in err
