"""The motion CPU: servo driver, behaviour modes, and the learning core (FSNN, SOM, SSGA-2)."""
