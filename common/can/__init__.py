"""The servo bus: the DBC protocol, the bus factory and the python-can-remote bridge."""
