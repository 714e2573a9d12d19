"""Contracts shared by every Hubot process: config, key space, messages, CAN, joints."""
