"""Config section for the behaviour coordinator: the ``auto`` policy and how known gestures are answered."""
from __future__ import annotations

from dataclasses import dataclass

from common.config import _fields as f

#: Kept here (not imported from motion_cpu) so common/ depends on nothing above it; a test checks they agree.
ANSWER_POLICIES = ("other_arm", "same_phase", "different_phase", "combination", "in_turn", "by_node", "random")


@dataclass
class BehaviourConfig:
    """When ``auto`` switches behaviour, and which both-arm answer interaction gives."""

    #: How often the coordinator runs the behaviour's tick (Hz).
    tick_rate_hz: float = 30.0
    #: Under auto, interaction or imitation goes back to search when no person was seen this long (s).
    person_lost_s: float = 5.0
    #: After an e-stop release (or a safe hold ends) the servos hold this long, then the mode's behaviour restarts (s).
    resume_after_s: float = 1.0
    #: A safe hold (foreign or forged CAN frames) ends once no such frame has been seen for this long (s);
    #: each new one starts the wait again, so an attack keeps the robot holding while it lasts.
    safe_hold_quiet_s: float = 3.0
    #: How a known gesture is answered: always one of other_arm, same_phase, different_phase,
    #: combination; or in_turn (cycle through them), by_node (node number picks), random (seeded).
    answer_policy: str = "in_turn"
    #: Different-phase answers start the second arm this fraction of the motion's duration later.
    phase_offset_fraction: float = 0.5
    #: Seed of the random answer policy (and of the motion picked for a combination).
    seed: int = 0
    #: An answer is played at the tempo of the gesture it answers: the learned motion's times are
    #: stretched by (this gesture's duration / the learned one's), within 1/x .. x of the learned
    #: tempo (1.0 = always at the learned tempo). Faster than the limits allow, the player slows it.
    answer_tempo_range: float = 1.5
    #: A known gesture answered in interaction is also a learning trial, in the background after its
    #: answer has played: its SOM node is refined and SSGA-2 starts from the node's best (eq. 6).
    refine_known: bool = True

    def __post_init__(self) -> None:
        s = "behaviour"
        f.number(s, "tick_rate_hz", self.tick_rate_hz, lo=1.0, hi=200.0)
        f.number(s, "person_lost_s", self.person_lost_s, lo=0.1, hi=600.0)
        f.number(s, "resume_after_s", self.resume_after_s, lo=0.0, hi=60.0)
        f.number(s, "safe_hold_quiet_s", self.safe_hold_quiet_s, lo=0.5, hi=3600.0)
        f.choice(s, "answer_policy", self.answer_policy, ANSWER_POLICIES)
        f.number(s, "phase_offset_fraction", self.phase_offset_fraction, lo=0.0, hi=1.0)
        f.number(s, "seed", self.seed, lo=0, integer=True)
        f.number(s, "answer_tempo_range", self.answer_tempo_range, lo=1.0, hi=10.0)
        f.bool_(s, "refine_known", self.refine_known)
