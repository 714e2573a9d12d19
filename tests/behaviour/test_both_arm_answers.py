"""Both-arm answers seen from sim truth (real processes: bridge, motion, sim): the hands' paths in
same-phase and different-phase answers, the measured phase offset against the configured one, and a
combination that plays two different learned shapes."""
from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest

from common.config import Config
from evaluation.hand_stream import publish, samples
from evaluation.known_gestures import seed_knowledge, shape
from foundation.stack import Stack
from helpers import wait_for

pytestmark = pytest.mark.slow
DURATION_S = 2.0
OFFSET_FRACTION = 0.4


class Recorder:
    """Motion events, and both hands' positions from sim truth with their receive times."""

    def __init__(self, stack) -> None:
        self.events: list[tuple[float, dict]] = []
        self.hands: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.lock = threading.Lock()
        self.subs = [stack.session.declare_subscriber(stack.keys.motion_events, self._event),
                     stack.session.declare_subscriber(stack.keys.sim_truth, self._truth)]

    def _event(self, sample) -> None:
        with self.lock:
            self.events.append((time.monotonic(), json.loads(sample.payload.to_bytes())))

    def _truth(self, sample) -> None:
        t = json.loads(sample.payload.to_bytes())
        with self.lock:
            self.hands.append((time.monotonic(), np.array(t["end_effectors"]["right"]),
                               np.array(t["end_effectors"]["left"])))

    def count(self, kind: str) -> int:
        with self.lock:
            return sum(1 for _, e in self.events if e["type"] == kind)

    def last(self, kind: str) -> tuple[float, dict]:
        with self.lock:
            return [(t, e["detail"]) for t, e in self.events if e["type"] == kind][-1]

    def close(self) -> None:
        for s in self.subs:
            s.undeclare()


def phase_lag_s(t: np.ndarray, a: np.ndarray, b: np.ndarray, span_s: float) -> float:
    """How much later signal b repeats signal a's first ``span_s`` seconds (s): least squared difference."""
    step = 0.01
    grid = np.arange(t[0], t[-1], step)
    a, b = np.interp(grid, t, a), np.interp(grid, t, b)
    n = int(span_s / step)
    errors = [np.mean((a[:n] - b[k:k + n]) ** 2) for k in range(0, len(grid) - n + 1)]
    return float(np.argmin(errors) * step)


def disparity(p: np.ndarray, q: np.ndarray) -> float:
    """Procrustes disparity (translation, scale, rotation) of two 2-D paths sampled alike."""
    p, q = p - p.mean(0), q - q.mean(0)
    p, q = p / np.linalg.norm(p), q / np.linalg.norm(q)
    u, s, vt = np.linalg.svd(p.T @ q)
    return float(1 - s.sum() ** 2)


def test_same_phase_different_phase_and_combination_from_sim_truth(tmp_path):
    cfg = Config()
    seed_knowledge(tmp_path, cfg, ("circle_cw", "up_down"), DURATION_S)
    stack = Stack(tmp_path, motion_args=["--mode", "interaction"],
                  extra=["--set", 'behaviour.answer_policy="in_turn"',
                         "--set", f"behaviour.phase_offset_fraction={OFFSET_FRACTION}",
                         "--set", "sim.truth_rate_hz=60"])
    rec = Recorder(stack)
    windows: dict[str, tuple[dict, np.ndarray, np.ndarray, np.ndarray]] = {}
    try:
        # In turn: other_arm, same_phase, different_phase, combination. An answer cut short (the behaviour
        # restarted: a safe hold on a loaded machine) moves the turn on, so gestures are shown until each
        # of the four has been played whole once (at most eight).
        for k in range(8):
            if len(windows) == 4:
                break
            before = rec.count("answered")
            for attempt in range(3):  # a gesture the loaded machine dropped is shown again, like a person would
                started = rec.count("answering")
                publish(stack.session, stack.keys.sensing_hand, samples(shape("circle_cw", 10 + k + 10 * attempt),
                                                                        DURATION_S))
                try:
                    wait_for(lambda: rec.count("answering") > started, 15, f"answer {k + 1} to start", step_s=0.1)
                    # An answer cut short (the behaviour restarted: a safe hold on a loaded machine) is asked again.
                    wait_for(lambda: rec.count("answered") > before, 60, f"answer {k + 1}", step_s=0.1)
                    break
                except AssertionError:
                    with rec.lock:
                        print(f"answer {k + 1} not played yet; events:", [e["type"] for _, e in rec.events[-16:]])
            assert rec.count("answered") > before, f"answer {k + 1} never played"
            assert rec.last("answered")[1]["answer"] == rec.last("answering")[1]["answer"]
            t_start, answering = rec.last("answering")
            t_end, _ = rec.last("answered")
            with rec.lock:
                hands = list(rec.hands)
            t = np.array([h[0] for h in hands])
            # From the end of the approach to the first configurations to the answer's end.
            keep = (t >= t_start + answering["approach_s"]) & (t <= t_end)
            windows[answering["answer"]] = (answering, t[keep], np.array([h[1] for h in hands])[keep],
                                            np.array([h[2] for h in hands])[keep])
    finally:
        rec.close()
        codes = stack.close()
    assert all(c == 0 for c in codes.values()), codes
    assert set(windows) == {"other_arm", "same_phase", "different_phase", "combination"}

    a, t, right, left = windows["same_phase"]
    assert sorted(a["arms"]) == ["left", "right"]
    assert np.ptp(right[:, 2]) > 0.05 and np.ptp(left[:, 2]) > 0.05  # both hands really drew
    same_lag = phase_lag_s(t, right[:, 2], left[:, 2], 0.8 * a["duration_s"])
    print(f"same phase lag {same_lag:.3f} s, disparity {disparity(right[:, 1:], left[:, 1:] * [-1, 1]):.4f}")
    assert abs(same_lag) <= 0.1, same_lag
    # Mirrored through the sagittal plane: the left hand's y is the right's, negated.
    assert disparity(right[:, 1:], left[:, 1:] * [-1, 1]) < 0.05

    a, t, right, left = windows["different_phase"]
    wanted = OFFSET_FRACTION * a["duration_s"]
    lag = phase_lag_s(t, right[:, 2], left[:, 2], 0.8 * a["duration_s"])
    print(f"different phase: configured {wanted:.3f} s, measured {lag:.3f} s; same phase {same_lag:.3f} s")
    assert abs(lag - wanted) <= 0.15, (lag, wanted)

    a, t, right, left = windows["combination"]
    moving = np.linalg.norm(np.diff(right, axis=0), axis=1) + np.linalg.norm(np.diff(left, axis=0), axis=1) > 1e-4
    r, l = right[1:][moving], left[1:][moving]
    assert disparity(r[:, 1:], l[:, 1:] * [-1, 1]) > 0.2  # two different learned shapes, one per arm
