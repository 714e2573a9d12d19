"""A person close to the camera fills most of the view: their change is not the room's, so the memory neither
restarts (it would take them in) nor darkens to match them (the light is judged beside them)."""
from __future__ import annotations

import numpy as np

from common.config.perception import SensingConfig
from evaluation.tracking import iou
from sensing_cpu.human_search import HumanSearch

#: The walk-in ends (the person stands, then gestures) by this frame.
STANDING_FROM = 150


def test_a_person_filling_most_of_the_view_stays_found_without_a_relearn(sequence):
    frames = sequence("close", 900, person_distance_m=0.8)
    search, ious, share = HumanSearch(SensingConfig()), [], []
    for i, (_, img, truth) in enumerate(frames):
        person = search.update(img)
        box = truth["person_bbox"]
        if i >= STANDING_FROM and box is not None:
            ious.append(0.0 if person is None else iou(person.bbox, box))
            share.append(box[2] * box[3] / (img.shape[0] * img.shape[1]))
    assert np.median(share) >= 0.8, np.median(share)  # the scene is what the test is about
    assert search.relearns == 0
    ious = np.asarray(ious)
    assert np.mean(ious >= 0.5) >= 0.95 and np.median(ious) >= 0.8, (np.mean(ious >= 0.5), np.median(ious))
