"""The actuator path: behaviours' requests -> arbiter -> jerk-limited trajectory generator -> servo driver -> CAN."""
