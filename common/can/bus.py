"""Open the python-can bus named by the config: a registry of backends, not an if/elif chain."""
from __future__ import annotations

import logging
from typing import Callable

import can

from common.config.network import CanConfig
from common.errors import BusError

log = logging.getLogger(__name__)


def _socketcan(cfg: CanConfig) -> can.BusABC:
    try:
        return can.Bus(interface="socketcan", channel=cfg.channel, receive_own_messages=False)
    except (OSError, can.CanError) as err:
        raise BusError(
            f"SocketCAN interface {cfg.channel!r} is not available ({err}). On a robot, bring it up "
            f"(deploy/vcan-setup.sh creates vcan0 for hardware-in-loop); on a kernel without SocketCAN "
            f"use can.interface=remote with hubot-canbus") from None


def _remote(cfg: CanConfig) -> can.BusABC:
    """The hubot-canbus bridge, presenting its token (can.bridge_token_file) in the handshake."""
    from common.can.remote import BridgeRefused, TokenMissing, TokenRemoteBus, read_token  # only remote clients

    try:
        token = read_token(cfg.bridge_token_file)
    except TokenMissing as err:
        raise BusError(f"no CAN bridge answers at {cfg.channel}: {err} (`hubot up` starts it)") from None
    try:
        return TokenRemoteBus(cfg.channel, token)
    except BridgeRefused as err:
        raise BusError(f"the CAN bridge at {cfg.channel} refused this client ({err}): its token is not the one in "
                       f"{cfg.bridge_token_file} (can.bridge_token_file) - do the bridge and this process share it?") from None
    except (OSError, can.CanError) as err:
        raise BusError(f"no CAN bridge answers at {cfg.channel} ({err}): start it with `hubot-canbus` "
                       f"(or `hubot up`, which starts it)") from None


def _virtual(cfg: CanConfig) -> can.BusABC:
    return can.Bus(interface="virtual", channel=cfg.channel, receive_own_messages=False)


BACKENDS: dict[str, Callable[[CanConfig], can.BusABC]] = {
    "socketcan": _socketcan,
    "remote": _remote,
    "virtual": _virtual,
}


def open_bus(cfg: CanConfig) -> can.BusABC:
    """Open the configured bus; raise BusError with what to do when it cannot be opened."""
    try:
        opener = BACKENDS[cfg.interface]
    except KeyError:
        raise BusError(f"unknown CAN interface {cfg.interface!r}; known: {', '.join(BACKENDS)}") from None
    bus = opener(cfg)
    log.info("CAN bus open: %s %s", cfg.interface, cfg.channel)
    return bus


def socketcan_available(channel: str = "vcan0") -> tuple[bool, str]:
    """Whether a SocketCAN interface can be opened here, and why not."""
    try:
        bus = can.Bus(interface="socketcan", channel=channel)
    except Exception as err:  # any failure means "not here"; the reason is reported to the user
        return False, f"SocketCAN {channel} unavailable: {err}"
    bus.shutdown()
    return True, ""
