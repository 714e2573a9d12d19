"""Arm planning: the URDF kinematics, eq. 7 fitness, image-to-workspace targets and SSGA-2 (eq. 5-7)."""
