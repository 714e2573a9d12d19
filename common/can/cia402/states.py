"""The CiA 402 drive state machine: statusword, controlword and the transition table, as pure functions.

The master (``common/can/cia402/master.py``) and the sim's drives (``sim/cia402_drive.py``)
both use it, so the two ends of the bus cannot disagree on what a word means. Numbers are
the transitions of CiA 402-2 (IEC 61800-7-201), figure "Finite state automaton".
"""
from __future__ import annotations

import enum
from typing import NamedTuple


class State(enum.Enum):
    """The eight states of a CiA 402 drive (the "power drive system" FSA)."""

    NOT_READY_TO_SWITCH_ON = "Not Ready to Switch On"
    SWITCH_ON_DISABLED = "Switch On Disabled"
    READY_TO_SWITCH_ON = "Ready to Switch On"
    SWITCHED_ON = "Switched On"
    OPERATION_ENABLED = "Operation Enabled"
    QUICK_STOP_ACTIVE = "Quick Stop Active"
    FAULT_REACTION_ACTIVE = "Fault Reaction Active"
    FAULT = "Fault"


class Command(enum.Enum):
    """The device control commands a controlword (0x6040) carries."""

    SHUTDOWN = "shutdown"
    SWITCH_ON = "switch on"  # also "disable operation" in Operation Enabled (transition 5)
    ENABLE_OPERATION = "enable operation"  # also "switch on + enable operation" (transition 3)
    DISABLE_VOLTAGE = "disable voltage"
    QUICK_STOP = "quick stop"
    FAULT_RESET = "fault reset"


class Event(enum.Enum):
    """Transitions the drive takes by itself, without a command."""

    POWER_ON = "power on"
    INITIALISED = "initialised"
    FAULT = "fault"
    REACTION_DONE = "fault reaction done"
    STOPPED = "quick stop done"  # only with quick stop option codes 1-3 (the drive then disables)


#: Statusword bits (0x6041).
SW_READY_TO_SWITCH_ON = 1 << 0
SW_SWITCHED_ON = 1 << 1
SW_OPERATION_ENABLED = 1 << 2
SW_FAULT = 1 << 3
SW_VOLTAGE_ENABLED = 1 << 4
SW_QUICK_STOP = 1 << 5  # active low: 0 = a quick stop is in progress
SW_SWITCH_ON_DISABLED = 1 << 6
SW_WARNING = 1 << 7
SW_REMOTE = 1 << 9
SW_TARGET_REACHED = 1 << 10
SW_INTERNAL_LIMIT = 1 << 11
SW_FOLLOWING_ERROR = 1 << 13  # operation mode specific: CSP "following error"

#: (mask, value) of the state bits of each state (CiA 402-2, table "State coding").
STATUS_PATTERNS: dict[State, tuple[int, int]] = {
    State.NOT_READY_TO_SWITCH_ON: (0x4F, 0x00),
    State.SWITCH_ON_DISABLED: (0x4F, 0x40),
    State.READY_TO_SWITCH_ON: (0x6F, 0x21),
    State.SWITCHED_ON: (0x6F, 0x23),
    State.OPERATION_ENABLED: (0x6F, 0x27),
    State.QUICK_STOP_ACTIVE: (0x6F, 0x07),
    State.FAULT_REACTION_ACTIVE: (0x4F, 0x0F),
    State.FAULT: (0x4F, 0x08),
}

#: The controlword each command is sent as (bit 7 fault reset, 3 enable operation, 2 quick stop
#: (active low), 1 enable voltage, 0 switch on).
CONTROLWORD: dict[Command, int] = {
    Command.SHUTDOWN: 0x0006,
    Command.SWITCH_ON: 0x0007,
    Command.ENABLE_OPERATION: 0x000F,
    Command.DISABLE_VOLTAGE: 0x0000,
    Command.QUICK_STOP: 0x0002,
    Command.FAULT_RESET: 0x0080,
}
CW_FAULT_RESET = 0x0080


class Transition(NamedTuple):
    """One arrow of the state machine: its number, where from, what triggers it, where to."""

    number: int
    source: State | None  # None: any state but the fault states (transition 13)
    trigger: tuple[Command | Event, ...]
    target: State


S = State
TRANSITIONS: tuple[Transition, ...] = (
    Transition(0, None, (Event.POWER_ON,), S.NOT_READY_TO_SWITCH_ON),
    Transition(1, S.NOT_READY_TO_SWITCH_ON, (Event.INITIALISED,), S.SWITCH_ON_DISABLED),
    Transition(2, S.SWITCH_ON_DISABLED, (Command.SHUTDOWN,), S.READY_TO_SWITCH_ON),
    Transition(3, S.READY_TO_SWITCH_ON, (Command.SWITCH_ON, Command.ENABLE_OPERATION), S.SWITCHED_ON),
    Transition(4, S.SWITCHED_ON, (Command.ENABLE_OPERATION,), S.OPERATION_ENABLED),
    Transition(5, S.OPERATION_ENABLED, (Command.SWITCH_ON,), S.SWITCHED_ON),
    Transition(6, S.SWITCHED_ON, (Command.SHUTDOWN,), S.READY_TO_SWITCH_ON),
    Transition(7, S.READY_TO_SWITCH_ON, (Command.DISABLE_VOLTAGE, Command.QUICK_STOP), S.SWITCH_ON_DISABLED),
    Transition(8, S.OPERATION_ENABLED, (Command.SHUTDOWN,), S.READY_TO_SWITCH_ON),
    Transition(9, S.OPERATION_ENABLED, (Command.DISABLE_VOLTAGE,), S.SWITCH_ON_DISABLED),
    Transition(10, S.SWITCHED_ON, (Command.DISABLE_VOLTAGE, Command.QUICK_STOP), S.SWITCH_ON_DISABLED),
    Transition(11, S.OPERATION_ENABLED, (Command.QUICK_STOP,), S.QUICK_STOP_ACTIVE),
    Transition(12, S.QUICK_STOP_ACTIVE, (Command.DISABLE_VOLTAGE, Event.STOPPED), S.SWITCH_ON_DISABLED),
    Transition(13, None, (Event.FAULT,), S.FAULT_REACTION_ACTIVE),
    Transition(14, S.FAULT_REACTION_ACTIVE, (Event.REACTION_DONE,), S.FAULT),
    Transition(15, S.FAULT, (Command.FAULT_RESET,), S.SWITCH_ON_DISABLED),
    Transition(16, S.QUICK_STOP_ACTIVE, (Command.ENABLE_OPERATION,), S.OPERATION_ENABLED),
)
BY_NUMBER: dict[int, Transition] = {t.number: t for t in TRANSITIONS}
_FAULT_STATES = (S.FAULT_REACTION_ACTIVE, S.FAULT)


def decode_statusword(statusword: int) -> State:
    """The state a statusword reports; ValueError when it matches none (or is not a u16)."""
    if not isinstance(statusword, int) or not 0 <= statusword <= 0xFFFF:
        raise ValueError(f"statusword {statusword!r} is not a 16-bit unsigned value")
    for state, (mask, value) in STATUS_PATTERNS.items():
        if statusword & mask == value:
            return state
    raise ValueError(f"statusword 0x{statusword:04X} matches no CiA 402 state (bits 0-3, 5, 6: "
                     f"0x{statusword & 0x6F:02X})")


def statusword(state: State, *, target_reached: bool = False, internal_limit: bool = False,
               following_error: bool = False, warning: bool = False) -> int:
    """The statusword a drive in ``state`` sends (remote bit set: the drive obeys the controlword)."""
    value = STATUS_PATTERNS[state][1] | SW_REMOTE
    if state not in (S.NOT_READY_TO_SWITCH_ON, S.SWITCH_ON_DISABLED, S.FAULT):
        value |= SW_VOLTAGE_ENABLED
    if target_reached:
        value |= SW_TARGET_REACHED
    if internal_limit:
        value |= SW_INTERNAL_LIMIT
    if following_error:
        value |= SW_FOLLOWING_ERROR
    if warning:
        value |= SW_WARNING
    return value


def decode_controlword(controlword: int, previous: int) -> Command | None:
    """The command in ``controlword``; ``previous`` is the one before it (fault reset is a 0 -> 1 edge of bit 7).

    None: no command (bit 7 held high after its edge). ValueError when it is not a u16.
    """
    for name, word in (("controlword", controlword), ("previous controlword", previous)):
        if not isinstance(word, int) or not 0 <= word <= 0xFFFF:
            raise ValueError(f"{name} {word!r} is not a 16-bit unsigned value")
    if controlword & CW_FAULT_RESET:
        return Command.FAULT_RESET if not previous & CW_FAULT_RESET else None
    if not controlword & 0x02:
        return Command.DISABLE_VOLTAGE  # xxxx xx0x
    if not controlword & 0x04:
        return Command.QUICK_STOP  # xxxx x01x
    if not controlword & 0x01:
        return Command.SHUTDOWN  # xxxx x110
    return Command.ENABLE_OPERATION if controlword & 0x08 else Command.SWITCH_ON  # xxxx 1111 / xxxx 0111


def controlword(command: Command) -> int:
    """The controlword that sends ``command``."""
    return CONTROLWORD[command]


def next_transition(state: State, trigger: Command | Event | None) -> Transition | None:
    """The transition ``trigger`` takes from ``state``; None when it takes none (the drive stays)."""
    if trigger is None:
        return None
    for t in TRANSITIONS:
        if trigger not in t.trigger:
            continue
        if t.source == state or (t.source is None and t.number == 13 and state not in _FAULT_STATES):
            return t
        if t.number == 0:
            return t  # power on: from wherever the drive was
    return None


def command_toward(state: State, goal: State) -> Command | None:
    """The master's next command on the way from ``state`` to ``goal``; None: wait (the drive moves by itself).

    ``goal`` is Operation Enabled (start-up, release), Quick Stop Active (e-stop: the drive
    ramps down and holds; a drive that is not enabled is disabled, never enabled) or Switch
    On Disabled. A fault is reset only on the way to Operation Enabled.
    """
    if goal is S.QUICK_STOP_ACTIVE:
        return Command.QUICK_STOP
    if goal is S.SWITCH_ON_DISABLED:
        return Command.DISABLE_VOLTAGE
    if goal is not S.OPERATION_ENABLED:
        raise ValueError(f"goal {goal.value!r}: a master steers to Operation Enabled, Quick Stop Active "
                         f"or Switch On Disabled")
    return {
        S.NOT_READY_TO_SWITCH_ON: None,
        S.SWITCH_ON_DISABLED: Command.SHUTDOWN,  # 2
        S.READY_TO_SWITCH_ON: Command.SWITCH_ON,  # 3
        S.SWITCHED_ON: Command.ENABLE_OPERATION,  # 4
        S.OPERATION_ENABLED: Command.ENABLE_OPERATION,  # stay
        S.QUICK_STOP_ACTIVE: Command.ENABLE_OPERATION,  # 16
        S.FAULT_REACTION_ACTIVE: None,  # 14 comes by itself
        S.FAULT: Command.FAULT_RESET,  # 15
    }[state]


def path(state: State, goal: State, limit: int = 8) -> list[int]:
    """The transition numbers the master's commands take from ``state`` to ``goal`` (for docs and tests)."""
    out: list[int] = []
    while state is not goal and len(out) < limit:
        t = next_transition(state, command_toward(state, goal))
        if t is None:
            break
        out.append(t.number)
        state = t.target
    return out
