"""How interaction answers a known gesture with both arms (paper section 4: "duplication in a same
phase, duplication in a different phase, and combination of different motions ... using both arms").

Four answers, each a list of (clip, delay) pairs for the player:
- ``other_arm``: the learned motion mirrored onto the other arm through the sagittal plane;
- ``same_phase``: on both arms at once (one of them mirrored);
- ``different_phase``: on both arms, the second starting later by a fraction of the duration;
- ``combination``: this motion on its arm, another learned motion mirrored on the other.
Which one is used when is the ``behaviour.answer_policy``: one of them always, ``in_turn``,
``by_node`` (node number picks it) or ``random`` (seeded).
"""
from __future__ import annotations

import random
from typing import Callable

from motion_cpu.planning.clip import Clip

ANSWERS = ("other_arm", "same_phase", "different_phase", "combination")
POLICIES = ANSWERS + ("in_turn", "by_node", "random")


class ReproductionPolicy:
    """Chooses an answer and builds its clips; ``others()`` lists the other learned motions."""

    def __init__(self, policy: str, phase_offset_fraction: float, seed: int,
                 others: Callable[[int], list[Clip]]) -> None:
        if policy not in POLICIES:
            raise ValueError(f"answer policy {policy!r} is not one of {', '.join(POLICIES)}")
        self.policy, self.phase_offset_fraction = policy, phase_offset_fraction
        self._others = others
        self._turn = 0
        self._rng = random.Random(seed)

    def choose(self, node: int) -> str:
        """The answer for this node under the policy."""
        if self.policy in ANSWERS:
            return self.policy
        if self.policy == "in_turn":
            answer = ANSWERS[self._turn % len(ANSWERS)]
            self._turn += 1
            return answer
        if self.policy == "by_node":
            return ANSWERS[node % len(ANSWERS)]
        return self._rng.choice(ANSWERS)

    def clips(self, answer: str, node: int, clip: Clip) -> tuple[str, list[tuple[Clip, float]]]:
        """The (clip, delay_s) list of an answer; ``combination`` without another motion falls back to same phase."""
        if answer == "other_arm":
            return answer, [(clip.on_other_arm(), 0.0)]
        if answer == "same_phase":
            return answer, [(clip, 0.0), (clip.on_other_arm(), 0.0)]
        if answer == "different_phase":
            return answer, [(clip, 0.0), (clip.on_other_arm(), self.phase_offset_fraction * clip.duration_s)]
        if answer == "combination":
            others = self._others(node)
            if others:
                other = others[self._rng.randrange(len(others))]
                if other.arm == clip.arm:
                    other = other.on_other_arm()
                return answer, [(clip, 0.0), (other, 0.0)]
            return "same_phase", [(clip, 0.0), (clip.on_other_arm(), 0.0)]
        raise ValueError(f"unknown answer {answer!r}")
