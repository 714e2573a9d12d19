"""Human search on a fake clock: the sweep covers the head's range, the base turns after an empty sweep,
a person found is centred and handed to interaction, a person lost is searched for again."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from common.config import load_config
from common.joints import BY_NAME
from common.modes import BehaviourName
from motion_cpu.actuation.arbiter import Channel
from motion_cpu.behaviour.search import TRACKING, TURNING, SearchBehaviour, sweep_points, turn_duration_s, turn_headings
from tests.behaviour.head_world import CAMERA, HFOV_DEG, HeadWorld, bearing_point


def make(world: HeadWorld, **changes) -> SearchBehaviour:
    cfg = dataclasses.replace(load_config().search, **changes)
    search = SearchBehaviour(cfg, world.ctx, CAMERA)
    search.enter(world.t_s)
    return search


def run(world: HeadWorld, search: SearchBehaviour, duration_s: float, until=None):
    return world.run(duration_s, search.on_human, search.tick, until)


def time_near(world: HeadWorld, point: tuple[float, float], tol_rad: float = 0.03) -> float:
    """Total time (s) the head spent within ``tol_rad`` of a (pan, tilt) point."""
    log = np.array(world.head_log)
    near = (np.abs(log[:, 1] - point[0]) <= tol_rad) & (np.abs(log[:, 2] - point[1]) <= tol_rad)
    return float(near.sum()) / world.command_rate_hz


def test_sweep_points_cover_the_pan_range_and_zig_zag_in_tilt():
    cfg = load_config().search
    points = sweep_points(cfg)
    pans = [p for p, _ in points]
    pan = BY_NAME["head_pan"]
    assert pans[0] == pytest.approx(pan.lower_rad) and pans[-1] == pytest.approx(pan.upper_rad)
    assert max(np.diff(pans)) <= cfg.sweep_pan_step_rad + 1e-9
    assert {t for _, t in points} == set(cfg.sweep_tilt_rad)
    # Neighbouring views overlap: the pan step is smaller than the camera's field of view.
    assert cfg.sweep_pan_step_rad < np.radians(load_config().camera.hfov_deg)


@pytest.mark.parametrize("pan, first", [(0.0, [2, 1, 0, 3, 4]), (0.5, [3, 4, 2, 1, 0]), (-1.2, [0, 1, 2, 3, 4]),
                                        (1.1, [4, 3, 2, 1, 0])])
def test_a_sweep_starts_at_the_nearest_point_and_goes_to_the_nearer_end_first(pan, first):
    world = HeadWorld()
    world.pose["head_pan"] = pan
    search = make(world)
    assert search._order == first


def test_an_empty_sweep_dwells_at_every_point_then_the_base_turns():
    world = HeadWorld()
    search = make(world)
    cfg = search.cfg
    run(world, search, 30.0, until=lambda _: search.phase == TURNING)
    assert search.phase == TURNING and search.sweeps == 1
    assert world.event_names() == ["base_turn"]
    for point in search.points:
        assert time_near(world, point) >= cfg.dwell_s - 0.02, point
    # Nothing moved the wheels during the sweep.
    assert all(r == 0.0 and l == 0.0 for _, r, l in world.wheels)
    assert world.arbiter.owner(Channel.BASE) == "search"


def test_the_turn_drives_the_wheels_in_opposite_senses_for_the_turn_angle_then_sweeps_again():
    world = HeadWorld()
    search = make(world)
    run(world, search, 30.0, until=lambda _: search.phase == TURNING)
    t_turn = world.t_s
    run(world, search, 10.0, until=lambda _: search.phase != TURNING)
    assert search.phase == "sweeping" and world.arbiter.owner(Channel.BASE) is None
    run(world, search, 2.0)  # the wheels ramp down after the release
    wheels = np.array([w for w in world.wheels if w[0] >= t_turn])
    assert wheels[:, 1].max() > 0.9 * search.cfg.base_turn_wheel_rad_s  # + turn: the right wheel forward
    assert np.allclose(wheels[:, 1], -wheels[:, 2])
    # The base yaw the wheels give (integrated) is the configured turn, within the ramps' rounding.
    cfg = search.cfg
    dt = 1.0 / world.command_rate_hz
    yaw = np.sum((wheels[:, 1] - wheels[:, 2]) * cfg.wheel_radius_m / cfg.wheel_track_m) * dt
    assert yaw == pytest.approx(cfg.base_turn_rad, rel=0.1)
    assert abs(wheels[-1, 1]) < 1e-6
    assert turn_duration_s(cfg) > 0


def _empty_sweep_turns(world: HeadWorld, search: SearchBehaviour, count: int) -> list[dict]:
    """Run empty sweeps until ``count`` base turns have ended; their events."""
    run(world, search, 200.0, until=lambda _: world.event_names().count("base_turn") >= count
        and search.phase != TURNING)
    return [kw for e, kw in world.events if e == "base_turn"]


def test_the_turns_go_out_to_each_side_and_back_home_in_turn():
    world = HeadWorld()
    search = make(world)
    a = search.cfg.base_turn_rad
    turns = _empty_sweep_turns(world, search, 4)
    run(world, search, 2.0)  # the wheels ramp down after the release
    assert [t["angle_rad"] for t in turns] == pytest.approx([a, -a, -a, a], abs=1e-3)
    assert [t["heading_rad"] for t in turns] == pytest.approx([a, 0.0, -a, 0.0], abs=1e-3)
    # The wheels took the base back where it began (integrated yaw), within the ramps' rounding.
    cfg = search.cfg
    wheels = np.array(world.wheels)
    yaw = np.sum((wheels[:, 1] - wheels[:, 2]) * cfg.wheel_radius_m / cfg.wheel_track_m) / world.command_rate_hz
    assert abs(yaw) <= 0.1 * a and search.heading_rad == pytest.approx(0.0, abs=1e-9)


def test_a_sweep_away_from_home_looks_only_where_the_home_sweep_does_not():
    world = HeadWorld()
    search = make(world)
    pan = BY_NAME["head_pan"]
    _empty_sweep_turns(world, search, 1)  # now facing +base_turn_rad
    away = [search.points[k][0] for k in search._order]
    assert away and all(not pan.lower_rad <= search.heading_rad + p <= pan.upper_rad for p in away), away
    assert len(away) < len(search.points)
    _empty_sweep_turns(world, search, 2)  # back home: the whole sweep
    assert search.heading_rad == pytest.approx(0.0) and len(search._order) == len(search.points)


def test_without_return_home_every_turn_goes_the_same_way_round():
    world = HeadWorld()
    search = make(world, return_home=False)
    a = search.cfg.base_turn_rad
    turns = _empty_sweep_turns(world, search, 3)
    assert [t["angle_rad"] for t in turns] == pytest.approx([a, a, a], abs=1e-3)
    assert search.heading_rad == pytest.approx(3 * a)


@pytest.mark.parametrize("step, furthest", [(np.pi / 2, 1), (0.8, 2), (0.5, 3)])
def test_the_turns_reach_out_until_the_head_covers_the_circle(step, furthest):
    cfg = dataclasses.replace(load_config().search, base_turn_rad=step)
    headings = turn_headings(cfg, HFOV_DEG)
    assert headings[1::2] == [0.0] * (2 * furthest)
    assert max(headings) == pytest.approx(furthest * step)
    reach = BY_NAME["head_pan"].upper_rad + np.radians(HFOV_DEG) / 2
    assert furthest * step + reach >= np.pi and (furthest - 1) * step + reach < np.pi


def test_a_person_in_view_is_found_centred_and_handed_to_interaction():
    world = HeadWorld(person=lambda t: bearing_point(0.3, -0.1) if t > 1.0 else None)
    search = make(world)
    suggestion = run(world, search, 12.0, until=lambda s: s is not None)
    assert suggestion is not None and suggestion.behaviour == BehaviourName.INTERACTION
    assert "centred" in suggestion.reason
    du, dv = search.servo.error_px
    assert max(abs(du), abs(dv)) <= search.cfg.centred_px
    assert search.phase == TRACKING and world.event_names() == ["person_found", "person_centred"]
    assert search.summary()["centred"] is True
    run(world, search, 1.0)  # centred and staying so: said once
    assert world.event_names().count("person_centred") == 1
    assert "base_turn" not in world.event_names()
    assert search.summary()["phase"] == "tracking"


def test_a_person_outside_the_first_view_is_found_by_the_sweep():
    # 1.0 rad to the robot's right: outside the view at pan 0 (half field of view 0.52 rad).
    world = HeadWorld(person=lambda t: bearing_point(-1.0, 0.0))
    search = make(world)
    suggestion = run(world, search, 20.0, until=lambda s: s is not None)
    assert suggestion is not None
    assert world.pose["head_pan"] == pytest.approx(-1.0, abs=0.05)


def test_a_person_who_leaves_is_lost_and_searched_for_again():
    present = {"on": True}
    world = HeadWorld(person=lambda t: bearing_point(0.2, 0.0) if present["on"] else None)
    search = make(world)
    assert run(world, search, 10.0, until=lambda s: s is not None) is not None
    present["on"] = False
    run(world, search, search.cfg.lost_timeout_s + 0.5)
    assert "person_lost" in world.event_names() and search.phase == "sweeping"
    # The new sweep starts where the person was last seen (the nearest dwell point).
    nearest = min(search.points, key=lambda p: abs(p[0] - 0.2))
    assert search.points[search._order[0]] == nearest
    present["on"] = True
    assert run(world, search, 15.0, until=lambda s: s is not None) is not None
    assert world.event_names().count("person_found") == 2


def test_exit_releases_every_channel_and_ticks_do_nothing_after():
    world = HeadWorld()
    search = make(world)
    run(world, search, 30.0, until=lambda _: search.phase == TURNING)
    search.exit(world.t_s)
    assert world.arbiter.owners() == {ch.value: None for ch in Channel}
    assert search.tick(world.t_s + 1.0) is None


def test_no_base_turn_when_disabled():
    world = HeadWorld()
    search = make(world, base_turn_rad=0.0)
    run(world, search, 25.0)
    assert search.sweeps >= 2 and "base_turn" not in world.event_names()
    assert world.arbiter.owner(Channel.BASE) is None


def test_a_box_that_never_changes_is_not_taken_for_a_person():
    """A left-over blob of sensing's memory: it stops counting after stale_s, the search sweeps on."""
    world = HeadWorld(person=lambda t: bearing_point(0.1, 0.0), frozen_box=True)
    search = make(world)
    run(world, search, search.cfg.stale_s + search.cfg.lost_timeout_s + 1.0)
    assert "person_lost" in world.event_names() and search.servo.stale > 0
    assert search.phase == "sweeping"


@pytest.mark.parametrize("memory_s", [20.0, 0.0], ids=["remembered", "not remembered"])
def test_a_left_over_found_again_and_again_is_passed_over_once_it_went_stale(memory_s):
    """The same frozen box where the sweep comes back to it: found once, then passed over while it is
    remembered; without the memory the sweep is caught by it again and again."""
    world = HeadWorld(person=lambda t: bearing_point(0.1, 0.0), frozen_box=True)
    search = make(world, base_turn_rad=0.0, stale_memory_s=memory_s)
    cycle_s = search.cfg.stale_s + search.cfg.lost_timeout_s
    run(world, search, 3 * cycle_s + 8.0)
    found = world.event_names().count("person_found")
    if memory_s > 0:
        assert found == 1 and search.servo.summary()["artefacts"] == 1, world.event_names()
        assert search.sweeps >= 1 and search.phase == "sweeping"
    else:
        assert found >= 3, world.event_names()


def test_a_person_where_a_left_over_was_is_found():
    """A moving person (the box changes) in the direction of a remembered artefact is a person."""
    world = HeadWorld(person=lambda t: bearing_point(0.1, 0.0), frozen_box=True)
    search = make(world, base_turn_rad=0.0)
    run(world, search, search.cfg.stale_s + search.cfg.lost_timeout_s + 1.0)
    assert "person_lost" in world.event_names() and search.servo.summary()["artefacts"] == 1
    world.frozen_box = False  # someone who moves stands there now
    world.events.clear()
    assert run(world, search, 15.0, until=lambda s: s is not None) is not None  # centred: interaction suggested
    assert "person_found" in world.event_names()


def _found_then_gone(**changes):
    present = {"on": True}
    world = HeadWorld(person=lambda t: bearing_point(0.2, 0.0) if present["on"] else None)
    search = make(world, **changes)
    assert run(world, search, 10.0, until=lambda s: s is not None) is not None
    present["on"] = False
    run(world, search, search.cfg.lost_timeout_s + 0.1, until=lambda _: "person_lost" in world.event_names())
    assert "person_lost" in world.event_names()
    return world, search


def test_a_lost_person_is_looked_for_where_they_were_last_seen_before_the_sweep():
    world, search = _found_then_gone(lost_dwell_s=4.0)
    lost_pan = world.pose["head_pan"]
    assert lost_pan == pytest.approx(0.2, abs=0.05)
    run(world, search, search.cfg.lost_dwell_s - 0.3)
    assert world.pose["head_pan"] == pytest.approx(lost_pan, abs=0.02)  # still looking there
    run(world, search, 1.0)  # the move to the nearest point (0.2 rad) and part of its dwell
    nearest = min(search.points, key=lambda p: abs(p[0] - 0.2))
    assert world.pose["head_pan"] == pytest.approx(nearest[0], abs=0.05)  # then the sweep, from the nearest point


def test_no_base_turn_soon_after_a_person_was_seen_but_later_there_is():
    world, search = _found_then_gone(no_turn_after_seen_s=40.0)
    # The person was last seen lost_timeout_s before they were declared lost: stop short of 40 s after that.
    run(world, search, 40.0 - search.cfg.lost_timeout_s - 0.5)
    assert search.sweeps >= 1 and "base_turn" not in world.event_names()
    run(world, search, 30.0, until=lambda _: search.phase == TURNING)
    assert search.phase == TURNING and world.event_names().count("base_turn") == 1


def test_a_person_beyond_the_head_s_reach_is_brought_within_it_by_turning_the_base_toward_them():
    """1.6 rad to the right: seen at the edge of the view with the head at its limit (-1.2), never centred by the head
    alone; the base turns toward them (clockwise) and the head centres them."""
    world = HeadWorld(person=lambda t: bearing_point(-1.6, 0.0))
    search = make(world)
    suggestion = run(world, search, 30.0, until=lambda s: s is not None)
    assert suggestion is not None and suggestion.behaviour == BehaviourName.INTERACTION
    turns = [kw for e, kw in world.events if e == "base_turn"]
    assert turns and turns[-1]["angle_rad"] < 0 and "toward the person" in turns[-1]["reason"]
    assert search.reach_turns >= 1 and world.base_yaw < -0.3
    assert world.event_names()[-1] == "person_centred"


def test_no_reach_turn_when_disabled():
    world = HeadWorld(person=lambda t: bearing_point(-1.6, 0.0))
    search = make(world, reach_turn_rad=0.0)
    assert run(world, search, 8.0, until=lambda s: s is not None) is None
    assert search.reach_turns == 0 and "person_centred" not in world.event_names()
