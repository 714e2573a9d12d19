"""The motion CPU's learning core: segmentation, FSNN (eq. 1-4), encoding, SOM, knowledge base, targets.

The public planning and kinematics API lives in :mod:`motion_cpu.planning.ssga2` and
:mod:`motion_cpu.planning.kinematics`; ``docs/learning.md`` describes all of it.
"""
