"""A lid's handle found from the object's points: a tab beyond its free edge, a knob on top."""

import numpy as np

from yoeo_robot.partfit.base import refine_part
from yoeo_robot.partfit.lid import front_tab, lid_handles
from yoeo_robot.parts import CLASS_IDS, PartEstimate

# hinge along +y (base) at x = 0.47, free edge toward the arm (-x), top face up at z = 0.21
R = np.column_stack([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
T = np.array([0.32, 0.0, 0.20])
EXTENTS = np.array([0.30, 0.30, 0.02])
FRONT = np.array([-1.0, 0.0, 0.0])
UP = np.array([0.0, 0.0, 1.0])


def _lid(R_=R, t=T, extents=EXTENTS) -> PartEstimate:
    return PartEstimate(
        CLASS_IDS["hinge_lid"], 0.6, R_, t, float(np.linalg.norm(extents)), extents, frame="base"
    ).with_prior_joint()


def _to_base(local: np.ndarray, R_=R, t=T) -> np.ndarray:
    return local @ R_.T + t


def _top(rng, n=6000, half=(0.15, 0.15), outline=None) -> np.ndarray:
    """Points (lid frame) on the top face z = +0.01, inside ``outline`` (x, y) -> bool."""
    xy = rng.uniform(-1, 1, (4 * n, 2)) * np.asarray(half)
    if outline is not None:
        xy = xy[outline(xy)]
    xy = xy[:n]
    return np.column_stack([xy, 0.01 + rng.normal(0, 0.001, len(xy))])


def _bar(rng, n=150, length=0.08, reach=0.03, z=0.0) -> np.ndarray:
    """A bar standing ``reach`` beyond the free edge (y = 0.15), at the lid's height."""
    return np.column_stack(
        [
            rng.uniform(-length / 2, length / 2, n),
            rng.uniform(0.15, 0.15 + reach, n),
            z + rng.uniform(-0.006, 0.006, n),
        ]
    )


def test_a_tab_beyond_the_free_edge_is_cut_off_the_outline():
    rng = np.random.default_rng(1)
    top, bar = _top(rng), _bar(rng)
    bar[:, 2] = 0.01
    patch = np.vstack([top, bar])
    tab = front_tab(patch)
    assert tab[len(top) :].mean() > 0.9 and tab[: len(top)].mean() < 0.01
    assert not front_tab(top).any()  # a plain rectangle has none
    # an oval narrows gradually toward its tip: that is lid, not a tab
    oval = _top(rng, outline=lambda xy: (xy[:, 0] / 0.15) ** 2 + (xy[:, 1] / 0.15) ** 2 <= 1)
    assert not front_tab(oval).any()


def test_a_tab_beyond_a_front_rim_seen_narrower_is_cut_off_too():
    """The last centimetre of the lid seen at 70 % of its width (its front rim at a slant),
    then a bar 8 cm wide: the bar is a tab; the same narrowing with nothing beyond is not,
    nor is an oval lid (each of them off by the edge rule alone, all but the first strip
    of the tab by the drop rule)."""
    from yoeo_robot.partfit.lid import TabConfig

    rng = np.random.default_rng(3)
    rim = lambda xy: (xy[:, 1] < 0.14) | (np.abs(xy[:, 0]) < 0.105)  # noqa: E731
    top, bar = _top(rng, outline=rim), _bar(rng)
    bar[:, 2] = 0.01
    patch = np.vstack([top, bar])
    tab = front_tab(patch)
    assert tab[len(top) :].mean() > 0.9 and tab[: len(top)].mean() < 0.01
    assert not front_tab(patch, TabConfig(drop_share=None)).any()  # the edge rule alone
    assert not front_tab(top).any()
    oval = _top(rng, outline=lambda xy: (xy[:, 0] / 0.15) ** 2 + (xy[:, 1] / 0.15) ** 2 <= 1)
    assert not front_tab(oval).any()


def test_the_lid_snapped_with_a_tab_keeps_its_own_edge_and_finds_the_handle_on_it():
    rng = np.random.default_rng(2)
    top, bar = _top(rng, n=4000), _bar(rng, n=400)
    context = _to_base(np.vstack([top, bar]))
    # the network took the bar for lid: its box reaches to the bar's end
    guess = _lid(t=T + np.array([-0.015, 0.0, 0.0]), extents=np.array([0.30, 0.33, 0.02]))
    refined, note = refine_part(guess, context, up=UP, front=FRONT, context=context)
    assert note.applied
    assert abs(refined.extents[1] - 0.30) < 0.01  # the lid ends where its full width does
    found = lid_handles(refined, context, UP)
    assert [face for face, _ in found] == ["free edge"]
    handle = found[0][1]
    assert int(handle.class_id) == CLASS_IDS["line_fixed_handle"]
    centre = _to_base(np.array([0.0, 0.165, 0.0]))
    assert np.linalg.norm(np.asarray(handle.t) - centre) < 0.01
    assert np.asarray(handle.R)[:, 2] @ FRONT > 0.99  # it stands off the free edge
    assert abs(np.asarray(handle.R)[:, 0] @ R[:, 0]) > 0.99  # its bar along the edge


def test_a_short_knob_on_the_free_edge_is_a_knob_though_the_slab_cuts_it_to_a_bar():
    """A round knob 2.3 cm across on the free edge, centred under the top: the top's slab
    keeps only its upper 1.1 cm (a bar's aspect, 2.3 x 1.1 cm); shorter than 3 cm along the
    edge, it is a knob all the same. A bar 5 cm long, as thin, stays a bar."""
    rng = np.random.default_rng(5)
    top = _top(rng, n=4000)
    for length, name in ((0.023, "round_fixed_handle"), (0.05, "line_fixed_handle")):
        part = _bar(rng, n=200, length=length, reach=0.025)
        part[:, 2] = rng.uniform(-0.001, 0.01, len(part))  # down to the slab's bottom
        context = _to_base(np.vstack([top, part]))
        found = lid_handles(_lid(), context, UP)
        assert [face for face, _ in found] == ["free edge"]
        assert int(found[0][1].class_id) == CLASS_IDS[name]


def test_a_bar_at_mid_height_of_a_thick_lids_edge_is_found():
    """A chest's lid 4.4 cm thick with a bar at the middle of its free edge's height, 1.5 cm
    under the top at its highest: below the top's own slab, found all the same."""
    rng = np.random.default_rng(6)
    extents = np.array([0.30, 0.30, 0.044])
    top = _top(rng, n=4000)
    top[:, 2] += 0.012  # the top face at z = +0.022
    front = np.column_stack(
        [rng.uniform(-0.15, 0.15, 800), np.full(800, 0.15), rng.uniform(-0.022, 0.022, 800)]
    )
    bar = _bar(rng, n=300, length=0.1, reach=0.03)
    bar[:, 2] = rng.uniform(-0.007, 0.007, len(bar))
    context = _to_base(np.vstack([top, front, bar]))
    found = lid_handles(_lid(extents=extents), context, UP)
    assert [face for face, _ in found] == ["free edge"]
    handle = found[0][1]
    assert int(handle.class_id) == CLASS_IDS["line_fixed_handle"]
    assert np.linalg.norm(np.asarray(handle.t) - _to_base(np.array([0.0, 0.165, 0.0]))) < 0.012


def test_a_knob_on_a_level_lid_is_found_and_an_open_lids_top_is_not_searched():
    rng = np.random.default_rng(3)
    knob = np.column_stack(
        [
            rng.normal(0.0, 0.006, 200),
            0.08 + rng.normal(0.0, 0.006, 200),
            rng.uniform(0.02, 0.04, 200),
        ]
    )
    points = np.vstack([_top(rng), knob])
    found = lid_handles(_lid(), _to_base(points), UP)
    assert [face for face, _ in found] == ["top"]
    assert np.linalg.norm(np.asarray(found[0][1].t) - _to_base(np.array([0.0, 0.08, 0.025]))) < 0.01
    # the same lid opened 40 deg: what stands off its top is not taken for a handle
    c, s = np.cos(np.radians(40)), np.sin(np.radians(40))
    tilt = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    opened = R @ tilt
    assert lid_handles(_lid(R_=opened), _to_base(points, R_=opened), UP) == []
    assert len(lid_handles(_lid(R_=opened), _to_base(points, R_=opened), None)) == 1


def test_a_plain_lid_has_no_handle():
    rng = np.random.default_rng(4)
    context = _to_base(_top(rng))
    assert lid_handles(_lid(), context, UP) == []


def test_a_knob_as_long_as_a_bar_is_turned_after_the_round_ones():
    from yoeo_robot.partfit.base import demote_long_knobs, footprint_elongation

    rng = np.random.default_rng(5)
    knob = PartEstimate(
        CLASS_IDS["hinge_knob"], 0.4, np.eye(3), np.zeros(3), 0.05, np.full(3, 0.03), frame="base"
    )
    disc = rng.normal(0.0, 0.01, (60, 3)) * [1.0, 1.0, 0.2]
    bar = rng.normal(0.0, 0.01, (60, 3)) * [4.0, 1.0, 0.2]
    assert footprint_elongation(knob, disc) < 1.5 < 3.0 < footprint_elongation(knob, bar)
    scores = [p.score for p in demote_long_knobs([knob, knob, knob], [disc, bar, None])]
    assert scores == [0.4, 0.1, 0.4]


def test_dense_inference_when_the_target_is_a_mounted_part():
    from yoeo_robot.run.resources import dense_inference

    assert dense_inference(None, "hinge_knob") and dense_inference(None, "line_fixed_handle")
    assert not dense_inference(None, "slider_drawer") and not dense_inference(None, "hinge_lid")
    assert dense_inference(True, "slider_drawer") and not dense_inference(False, "hinge_knob")
