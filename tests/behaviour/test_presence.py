"""Presence: a moving detection near the middle or the glove keeps the person; a frozen box does not."""
from common.messages import HandSample, HumanObservation
from motion_cpu.behaviour.presence import Presence


def seen(t, box, centroid=(80.0, 60.0)):
    return HumanObservation(frame=int(t * 30), stamp=t, detected=True, bbox=list(box), centroid=list(centroid))


def test_a_frozen_box_is_not_presence_but_the_glove_is():
    p = Presence((160, 120))
    p.reset(0.0)
    for k in range(1, 300):
        p.human(seen(k / 30, [70, 20, 20, 80]), k / 30)
    assert p.lost_for_s(10.0) > 9.0  # the same box for 10 s: a left-over, not a person
    p.hand(HandSample(frame=1, stamp=10.0, found=True, u=80.0, v=50.0), 10.0)
    assert p.lost_for_s(10.5) == 0.5


def test_a_moving_box_near_the_middle_is_presence_one_at_the_edge_is_not():
    p = Presence((160, 120))
    p.reset(0.0)
    p.human(seen(1.0, [70, 20, 20, 80]), 1.0)
    p.human(seen(2.0, [71, 20, 20, 80]), 2.0)
    assert p.lost_for_s(2.0) == 0.0
    p.human(seen(3.0, [5, 20, 20, 80], centroid=(10.0, 60.0)), 3.0)
    p.human(seen(4.0, [8, 20, 20, 80], centroid=(12.0, 60.0)), 4.0)
    assert p.lost_for_s(4.0) == 2.0
