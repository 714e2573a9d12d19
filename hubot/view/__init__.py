"""Seeing the robot live and afterwards: the stack's Zenoh keys as Foxglove messages (docs/view.md).

``topics`` names the channels, ``translate`` turns payloads into them, ``robot`` draws the robot,
``server`` is ``hubot view``'s WebSocket server; ``hubot/record.py`` writes the same channels.
"""
