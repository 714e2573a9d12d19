"""The simulated Hubot: PyBullet robot, CAN servo bank, room, person and head camera."""
