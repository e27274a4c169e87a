"""What the network is shown: the object's box grown by a margin, resampled evenly."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial import cKDTree

from yoeo_robot.capture.base import Capture
from yoeo_robot.geometry import make_T
from yoeo_robot.planning.collision import ObjectBox
from yoeo_robot.run.perception import even_subsample, object_view


def _dense_and_sparse(rng):
    """A plane whose left half is sampled 9x denser than its right half (near vs far)."""
    left = np.column_stack(
        [rng.uniform(-0.5, 0, 45000), rng.uniform(-0.5, 0.5, 45000), np.zeros(45000)]
    )
    right = np.column_stack(
        [rng.uniform(0, 0.5, 5000), rng.uniform(-0.5, 0.5, 5000), np.zeros(5000)]
    )
    return np.concatenate([left, right])


def test_even_subsample_evens_out_the_density():
    rng = np.random.default_rng(0)
    points = _dense_and_sparse(rng)
    pick = even_subsample(points, 4000, rng)
    assert len(pick) == 4000 and len(np.unique(pick)) == 4000
    share_right = np.mean(points[pick, 0] > 0)
    assert 0.4 < share_right < 0.6  # random picks would give 10 %
    spacing, _ = cKDTree(points[pick]).query(points[pick], k=2)
    assert np.percentile(spacing[:, 1], 95) < 3 * np.median(spacing[:, 1])


def test_object_view_crops_to_the_grown_box():
    rng = np.random.default_rng(1)
    points = rng.uniform(-1, 1, (20000, 3))
    capture = Capture(points=points, colors=None, intrinsics=None, image_size=None, source="test")
    box = ObjectBox(make_T(None, [0.2, 0.0, 0.0]), np.array([0.4, 0.4, 0.4]))
    view = object_view(capture, box, np.eye(4), context_margin_m=0.1, input_points=100000, rng=rng)
    inside = np.all(np.abs(points - [0.2, 0, 0]) <= 0.3, axis=1)
    assert np.array_equal(view, np.flatnonzero(inside))
    small = object_view(capture, box, np.eye(4), context_margin_m=0.1, input_points=500, rng=rng)
    assert len(small) == 500 and set(small) <= set(view)
    only = object_view(
        capture, box, np.eye(4), context_margin_m=0.0, input_points=500, rng=rng,
        object_index=np.arange(100),
    )  # fmt: skip
    assert np.array_equal(only, np.arange(100))


def _part(class_id, t, score, size=0.2):
    from yoeo_robot.parts import PartEstimate

    return PartEstimate(
        class_id, score, np.eye(3), np.asarray(t, float), size * 1.7, np.full(3, size)
    )


FACES_MINUS_X = np.column_stack([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
"""A part frame (base frame) whose face normal z points along -x, toward the arm."""


def _base_part(class_name, score, t, scale, extents, R=FACES_MINUS_X):
    """A part estimate in the base frame (class by name)."""
    from yoeo_robot.parts import CLASS_IDS, PartEstimate

    return PartEstimate(
        CLASS_IDS[class_name], score, R, np.array(t, float), scale, np.array(extents, float),
        frame="base",
    )  # fmt: skip


def test_merge_keeps_the_best_estimate_of_each_part():
    from yoeo_robot.run.perception import merge_parts

    parts = [
        _part(5, [0.0, 0.0, 0.0], 0.6),
        _part(5, [0.02, 0.0, 0.0], 0.9),  # the same drawer, seen on another subset
        _part(5, [0.0, 0.3, 0.0], 0.5),  # the drawer below it
        _part(1, [0.01, 0.0, 0.0], 0.7),  # a handle on the first one: another class
    ]
    merged = merge_parts(parts)
    assert [(p.class_id, p.score) for p in merged] == [(5, 0.9), (1, 0.7), (5, 0.5)]


def test_consensus_merge_takes_the_agreeing_estimate_and_scores_support():
    from yoeo_robot.geometry import rotation_about
    from yoeo_robot.run.perception import merge_parts

    def turned(part, deg):
        from dataclasses import replace

        return replace(part, R=rotation_about(np.array([0.0, 0.0, 1.0]), np.radians(deg)))

    a = _part(5, [0.0, 0.0, 0.0], 0.5, size=0.3)
    parts = [
        turned(_part(5, [0.01, 0.0, 0.0], 0.9, size=0.3), 40),  # the outlier scores highest
        a,
        _part(5, [0.0, 0.01, 0.0], 0.6, size=0.3),
        _part(5, [0.0, 0.6, 0.0], 0.95),  # another drawer, found by one pass of three
    ]
    passes = [0, 1, 2, 0]
    best = merge_parts(parts, pass_index=passes, passes=3, mode="best")
    assert [p.score for p in best] == [0.95, 0.9]
    merged = merge_parts(parts, pass_index=passes, passes=3, mode="consensus")
    assert len(merged) == 2
    found_by_all, found_once = merged
    assert np.allclose(found_by_all.R, np.eye(3)) and np.allclose(found_by_all.t, a.t)
    assert found_by_all.score == (0.9 + 0.5 + 0.6) / 3
    assert found_once.score == 0.95 / 3
    # two estimates from one pass count once, with that pass's best score
    twice = merge_parts(parts[:2], pass_index=[0, 0], passes=2, mode="consensus")
    assert [p.score for p in twice] == [0.9 / 2]


def test_consensus_merge_needs_the_passes():
    import pytest

    from yoeo_robot.errors import InputError
    from yoeo_robot.run.perception import merge_parts

    with pytest.raises(InputError, match="pass"):
        merge_parts([_part(5, [0, 0, 0], 0.5)], mode="consensus")
    with pytest.raises(InputError, match="unknown merge mode 'mean'"):
        merge_parts([_part(5, [0, 0, 0], 0.5)], mode="mean")


def test_passes_run_the_network_on_other_subsets(tiny_model):
    from yoeo_robot.perception.estimator import load_estimator
    from yoeo_robot.run.perception import predict_passes

    estimator = load_estimator(tiny_model, num_points=1024)
    points = np.random.default_rng(5).uniform(-0.2, 0.2, (3000, 3)) + np.array([0.0, 0.0, 1.0])
    seen = []
    predict = estimator.predict

    def predict_and_note(*args, **kwargs):
        out = predict(*args, **kwargs)
        seen.append((estimator.seed, tuple(out.network_index[:5])))
        return out

    estimator.predict = predict_and_note
    one = predict_passes(estimator, points, None, 1)
    three = predict_passes(estimator, points, None, 3)
    assert estimator.seed == 0
    assert [s for s, _ in seen] == [0, 0, 1, 2]
    assert len({subset for _, subset in seen[1:]}) == 3, "each pass sees other points"
    assert np.array_equal(one.sem_label, three.sem_label)  # per point: the first pass
    for i, a in enumerate(three.parts):
        for b in three.parts[i + 1 :]:
            if a.class_id == b.class_id:
                reach = max(0.03, 0.25 * min(a.scale, b.scale))
                assert np.linalg.norm(a.t - b.t) >= reach, "merged parts are distinct"


def test_targets_by_score_then_nearest_the_workspace_centre():
    from yoeo_robot.planning.task import load_task
    from yoeo_robot.run.targets import target_candidates

    task = load_task("drawer")
    parts = [
        _part(5, [0.3, 0.3, 0.1], 0.93),
        _part(5, [0.6, 0.0, 0.5], 0.91),  # as good, and nearer the centre
        _part(5, [0.6, 0.0, 0.6], 0.55),
        _part(1, [1.5, 1.5, 1.5], 0.99),  # not a drawer (and on no drawer's face)
    ]
    from yoeo_robot.partfit.protocol import Refinement

    def notes(applied, found_by=("network",) * 4):
        return [
            Refinement(np.zeros(3), a, found_by=f) for a, f in zip(applied, found_by, strict=True)
        ]

    order = target_candidates(task, parts, 2, np.array([0.6, 0.0, 0.6]))
    assert order == [1, 0]
    # a part whose box its own points contradicted (refinement not applied) goes last
    snapped = [True, False, True, True]
    order = target_candidates(task, parts, 3, np.array([0.6, 0.0, 0.6]), notes=notes(snapped))
    assert order == [0, 2, 1]
    # a part fitted whole to its points (a bucket handle's arch) goes first, whatever its score
    fitted = notes(snapped, ("network", "network", "arch fit", "network"))
    order = target_candidates(task, parts, 3, np.array([0.6, 0.0, 0.6]), notes=fitted)
    assert order == [2, 0, 1]
    # a last resort (a drawer front fitted to the drawer points) comes after all others
    last = notes(snapped, ("network", "network", "front fit", "network"))
    order = target_candidates(task, parts, 3, np.array([0.6, 0.0, 0.6]), notes=last)
    assert order == [0, 1, 2]
    # before all that, a drawer with a handle on its face (+z) comes before those without
    handled = [*parts[:3], _part(1, [0.6, 0.0, 0.7], 0.5, size=0.03)]
    order = target_candidates(task, handled, 3, np.array([0.6, 0.0, 0.6]), notes=last)
    assert order == [2, 0, 1]


def test_knobs_low_scores_rank_by_their_ratio_to_the_best():
    """Knobs score 0.05-0.3: a knob scoring 1.7 times another's comes first wherever it
    stands; one within a factor 1.5 of the best ties with it, and the nearer goes first."""
    from yoeo_robot.planning.task import load_task
    from yoeo_robot.run.targets import target_candidates

    task = load_task("hinge_knob")
    centre = np.array([0.6, 0.0, 0.4])
    near, far = [0.6, 0.0, 0.45], [0.6, 0.3, 0.6]
    parts = [_part(8, far, 0.088, size=0.04), _part(8, near, 0.051, size=0.04)]
    assert target_candidates(task, parts, 4, centre) == [0, 1]
    parts = [_part(8, far, 0.088, size=0.04), _part(8, near, 0.07, size=0.04)]
    assert target_candidates(task, parts, 4, centre) == [1, 0]


def test_the_fits_are_offered_the_objects_points_only():
    """The view also holds some of the table around the object: the arch fit gets the
    object's points with their labels, a front fit those labelled drawer."""
    from types import SimpleNamespace

    from yoeo_robot.partfit.base import ARCH_LABELS, labelled_points, object_labels
    from yoeo_robot.parts import CLASS_IDS

    view = np.array([10, 11, 12, 13, 14, 15])
    labels = np.array(
        [CLASS_IDS[n] for n in ("hinge_handle", "hinge_lid", "background", "hinge_handle")]
        + [CLASS_IDS["hinge_lid"], CLASS_IDS["slider_drawer"]]
    )
    segmentation = SimpleNamespace(object_index=np.array([10, 11, 12, 14, 15]))  # not 13
    seen, seen_labels = object_labels(view, labels, segmentation)
    assert seen.tolist() == [10, 11, 12, 14, 15]
    assert seen_labels.tolist() == labels[[0, 1, 2, 4, 5]].tolist()
    assert labelled_points(view, labels, segmentation, ARCH_LABELS).tolist() == [10, 11, 14]
    assert labelled_points(view, labels, segmentation, ("hinge_handle",)).tolist() == [10]


def test_the_run_report_says_how_each_part_was_found():
    from yoeo_robot.partfit.protocol import Refinement

    z = np.zeros(3)
    arch = Refinement(z, True, "arch fitted to 90 of 120 points", found_by="arch fit")
    front = Refinement(z, True, "found standing off the front of part 2", found_by="drawer front")
    snapped = Refinement(z, False, "shift 0.2 m too large")
    assert [r.found_by for r in (arch, front, snapped)] == ["arch fit", "drawer front", "network"]
    assert arch.fitted and not front.fitted and not snapped.fitted  # only an arch goes first
    assert arch.to_dict()["found_by"] == "arch fit" and arch.to_dict()["fitted"] is True


def test_a_handle_its_points_contradict_yields_to_one_found_off_the_drawer_front():
    """A fixed handle whose refinement was refused keeps a quarter of its score, below the
    handle found standing off the drawer's front (half the drawer's score): the planner
    (``find_handle``, by score) pulls the trusted one."""
    from yoeo_robot.partfit.base import demote_unsnapped_handles
    from yoeo_robot.partfit.protocol import Refinement
    from yoeo_robot.planning.policy import find_handle
    from yoeo_robot.planning.task import load_task

    drawer = _base_part(
        "slider_drawer", 0.8, [0.6, 0.0, 0.3], 0.5, [0.4, 0.15, 0.35]
    ).with_prior_joint()
    handle = _base_part("line_fixed_handle", 0.7, [0.41, 0.05, 0.3], 0.2, [0.15, 0.02, 0.03])
    found = replace(handle, t=np.array([0.41, 0.0, 0.3]), score=0.5 * drawer.score)
    z = np.zeros(3)
    notes = [
        Refinement(z, True),
        Refinement(z, False, "shift 0.166 m too large"),
        Refinement(z, True, "found standing off the front of part 0"),
    ]
    task = load_task("drawer")
    parts = [drawer, handle, found]
    assert find_handle(task, parts, 0) == 1  # by score alone: the contradicted one
    demoted = demote_unsnapped_handles(parts, notes)
    assert demoted[1].score == pytest.approx(0.25 * 0.7) and demoted[2] is found
    assert find_handle(task, demoted, 0) == 2


def test_a_drawer_on_the_face_of_a_better_door_is_taken_for_part_of_it():
    """An oven's door strip the network took for a drawer yields to the drawer below: the
    handle found off that strip is the door's."""
    from yoeo_robot.partfit.base import BaseStageConfig, demote_drawers_on_doors
    from yoeo_robot.partfit.protocol import Refinement

    rng = np.random.default_rng(4)
    door = _base_part("hinge_door", 0.4, [0.4, 0.0, 0.45], 0.8, [0.6, 0.45, 0.04])
    strip = _base_part("slider_drawer", 0.2, [0.55, 0.0, 0.6], 0.5, [0.4, 0.15, 0.35])
    below = replace(strip, t=np.array([0.55, 0.0, 0.12]), score=0.15)
    on_door = np.column_stack(
        [np.full(300, 0.38), rng.uniform(-0.2, 0.2, 300), rng.uniform(0.53, 0.67, 300)]
    )
    on_drawer = np.column_stack(
        [np.full(300, 0.38), rng.uniform(-0.2, 0.2, 300), rng.uniform(0.05, 0.19, 300)]
    )
    z = np.zeros(3)
    parts = [door, strip, below]
    points = [None, on_door, on_drawer]
    applied = [Refinement(z, True)] * 3
    out = demote_drawers_on_doors(parts, applied, points)
    assert out[1].score == pytest.approx(BaseStageConfig().on_door_score * 0.2)
    assert out[0] is door and out[2] is below
    # a door scoring lower, or one whose box its points contradicted, demotes nothing
    weak = [replace(door, score=0.1), strip, below]
    assert demote_drawers_on_doors(weak, applied, points)[1] is strip
    refused = [Refinement(z, False, "shift 0.3 m too large"), *applied[1:]]
    assert demote_drawers_on_doors(parts, refused, points)[1] is strip


def test_a_drawer_grasped_by_an_upright_pull_is_taken_for_a_door():
    """A cabinet's door the network took for a drawer: the handle on its face stands
    upright by its edge, a door's pull. That "drawer" is planned on after the one with a
    level pull, whatever the scores; a knob (short either way) and a level bar change
    nothing."""
    from yoeo_robot.partfit.mounted import is_upright_pull
    from yoeo_robot.planning.task import load_task
    from yoeo_robot.run.targets import target_candidates

    task = load_task("drawer")
    door_like = _base_part("slider_drawer", 0.6, [0.55, 0.0, 0.45], 0.6, [0.4, 0.3, 0.35])
    drawer = replace(
        door_like, score=0.2, t=np.array([0.55, 0.0, 0.12]), extents=np.array([0.4, 0.15, 0.35])
    )
    # the pull's bar along its x; an upright bar has its x vertical
    upright = np.column_stack([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    pull = _base_part(
        "line_fixed_handle", 0.2, [0.36, 0.15, 0.45], 0.1, [0.12, 0.02, 0.03], upright
    )
    level = replace(pull, R=FACES_MINUS_X, t=np.array([0.36, 0.0, 0.12]))
    knob = replace(pull, extents=np.array([0.035, 0.02, 0.03]))
    assert is_upright_pull(pull) and not is_upright_pull(level) and not is_upright_pull(knob)
    centre = np.array([0.6, 0.0, 0.4])
    parts = [door_like, drawer, pull, level]
    assert target_candidates(task, parts, 4, centre) == [1, 0]
    # without the pull the higher score leads; the limit can leave the door out
    assert target_candidates(task, [door_like, drawer, knob, level], 4, centre) == [0, 1]
    assert target_candidates(task, parts, 1, centre) == [1]
