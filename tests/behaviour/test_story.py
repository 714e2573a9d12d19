"""The paper's story in real processes with no operator (sim, sensing, motion, CAN bridge, mode auto):
the person starts out of view; the robot finds them, centres them, learns two novel gestures by
imitation, and answers a repeated one on both arms; on either servo protocol (the Hubot protocol,
or the joints as CiA 402 drives). Asserted from Zenoh events and sim truth."""
from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest

from common.config.search import SearchConfig
from foundation.stack import Stack
from helpers import wait_for

pytestmark = pytest.mark.slow
#: The person is centred this long before search hands over (s).
CENTRED_HOLD_S = SearchConfig().centred_hold_s
#: A seeded entry whose spot lies outside the head camera's view at pan 0 (bearing beyond 30 deg).
SCENE = ["--set", "sim.person_seeded_path=true", "--set", "sim.person_bearing_range_deg=[38.0, 48.0]",
         "--set", "sim.person_enter_s=5.0", "--set", 'sim.gestures=["circle_cw", "up_down"]',
         "--set", "sim.gesture_repetitions=1", "--set", "sim.pause_s=2.5",
         "--set", 'behaviour.answer_policy="same_phase"']


class Story:
    """Events in order, the sim's truth (person in the image, hands) and what sensing saw, as they arrive."""

    def __init__(self, stack) -> None:
        self.events: list[dict] = []
        self.truth: list[dict] = []
        self.seen: list[dict] = []  # hubot/sensing/human, with the test's clock (for a failure's message)
        self.lock = threading.Lock()
        self.subs = [stack.session.declare_subscriber(stack.keys.motion_events, self._event),
                     stack.session.declare_subscriber(stack.keys.sim_truth, self._truth),
                     stack.session.declare_subscriber(stack.keys.sensing_human, self._seen)]

    def _event(self, sample) -> None:
        with self.lock:
            self.events.append(json.loads(sample.payload.to_bytes()))

    def _truth(self, sample) -> None:
        with self.lock:
            self.truth.append(json.loads(sample.payload.to_bytes()))

    def _seen(self, sample) -> None:
        with self.lock:
            self.seen.append(dict(json.loads(sample.payload.to_bytes()), received=time.time()))

    def sightings(self, until_s: float) -> str:
        """What sensing reported as a person up to ``until_s`` (wall clock), a line per change of box."""
        with self.lock:
            seen = [h for h in self.seen if h["received"] <= until_s]
        lines, last = [], None
        for h in seen:
            box = tuple(round(x) for x in h["bbox"]) if h.get("detected") and h.get("bbox") else None
            if box != last:
                lines.append(f"  {h['received'] - until_s:+6.2f} s frame {h['frame']}: {box or 'nobody'}")
                last = box
        return "\n".join(lines[-30:])

    def of(self, kind: str) -> list[dict]:
        with self.lock:
            return [e for e in self.events if e["type"] == kind]

    def describe(self) -> str:
        """The events so far, one short line each (what a failed wait shows)."""
        with self.lock:
            events = list(self.events)
        keep = ("behaviour", "reason", "node", "new", "arms", "quantisation_error", "process")
        return "\n".join(f"  {e['type']} " + " ".join(f"{k}={e['detail'][k]}" for k in keep if k in e.get("detail", {}))
                         for e in events if e["type"] not in ("rejected",))

    def close(self) -> None:
        for s in self.subs:
            s.undeclare()


def _the_story(story: Story) -> tuple[dict, list[dict], dict]:
    """Wait for each step of the story in turn: the hand-over, two novel gestures, an answer on both arms."""
    changed = wait_for(lambda: next((e for e in story.of("behaviour_changed")
                                     if e["detail"]["behaviour"] == "interaction"), None), 90,
                       "search to hand over to interaction", step_s=0.2)
    trials = wait_for(lambda: (t := [e for e in story.of("trial") if e["detail"]["new"]]) and
                      len({e["detail"]["node"] for e in t}) >= 2 and t, 240, "two novel gestures learned",
                      step_s=0.5)
    answer = wait_for(lambda: next((e for e in story.of("answering")
                                    if sorted(e["detail"]["arms"]) == ["left", "right"]), None), 240,
                      "a repeated gesture answered on both arms", step_s=0.5)
    wait_for(lambda: any(e["detail"]["node"] == answer["detail"]["node"] for e in story.of("answered")), 60,
             "the answer played to its end", step_s=0.2)
    return changed, trials, answer


@pytest.mark.parametrize("protocol", ["hubot", "cia402"])
def test_finds_centres_learns_two_gestures_and_answers_a_repeat_on_both_arms(tmp_path, protocol):
    stack = Stack(tmp_path, camera=True, extra=SCENE + ["--set", f"can.protocol={protocol}"])
    story = Story(stack)
    try:
        try:
            changed, trials, answer = _the_story(story)
        except AssertionError as err:
            raise AssertionError(f"{err}; the events:\n{story.describe()}") from None
        with story.lock:
            truth = list(story.truth)
            events = list(story.events)
    finally:
        story.close()
        codes = stack.close()
    assert all(c == 0 for c in codes.values()), codes
    # The person entered, and stood, outside the view of the head at rest: the robot had to turn to see
    # them. (Whether the sweeping head happens to face their path as they walk in depends on when the
    # servos came up, so the check is on the room, not on the frames of their first second.)
    half_fov = np.radians(stack.cfg.camera.hfov_deg) / 2
    present = [t for t in truth if t.get("person") and t["person"].get("state") not in (None, "absent")]
    standing = [t for t in present if t["person"]["state"] == "pause"]
    assert present and abs(present[0]["person"]["bearing_rad"]) > half_fov, present[:1]
    assert standing and all(abs(t["person"]["bearing_rad"]) > half_fov for t in standing)
    # Search found and centred them before interaction began: sim truth over the hold before the event,
    # picked by the wall-clock stamps both processes put on (the two keys may arrive out of step).
    window = [t for t in truth if changed["stamp"] - CENTRED_HOLD_S <= t["stamp"] <= changed["stamp"]]
    at = [t for t in window if t.get("person") and t["person"].get("centroid_px")]
    entered = next((f"{t['stamp'] - changed['stamp']:+.2f} s" for t in present), "never")
    assert at, (f"no view of the person when search handed over ({len(window)} truth frames in the hold; the "
                f"person came in {entered} from it); "
                f"what sensing took for a person, from the hand-over:\n{story.sightings(changed['stamp'])}"
                f"\nthe events:\n{story.describe()}")
    u, v = np.median([t["person"]["centroid_px"] for t in at], axis=0)
    assert abs(u - 80) <= 16, (u, v)
    assert "centred" in changed["detail"]["reason"]
    # Both novel gestures went through imitation under auto, each entered from interaction.
    kinds = [(e["type"], e["detail"].get("behaviour")) for e in events if e["type"] in ("behaviour_changed", "trial")]
    assert ("behaviour_changed", "imitation") in kinds
    assert all(e["detail"]["mode"] == "auto" for e in events if e["type"] == "behaviour_changed")
    # The answer moved both hands (sim truth over the 5 s after it began).
    hands = [t for t in truth if answer["stamp"] <= t["stamp"] <= answer["stamp"] + 5.0]
    right = np.array([t["end_effectors"]["right"] for t in hands])
    left = np.array([t["end_effectors"]["left"] for t in hands])
    assert np.ptp(right[:, 2]) > 0.03 and np.ptp(left[:, 2]) > 0.03
    assert len(trials) >= 2
