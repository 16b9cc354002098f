"""Dimensions of the robot head, as built by ``robot/urdf/head.urdf``.

Plain constants (no PyBullet), so that scenario validation can use them without starting
a physics client. ``tests/robot/test_head.py`` checks them against the loaded URDF.

Frames follow REP-103: x forward, y left, z up. Lengths are metres.
"""

from __future__ import annotations

#: Radius of the spherical head, m (the spherical-head model's ``a``).
HEAD_RADIUS_M = 0.0875
#: Height of the head centre (the neck-tilt axis) above the robot's base, m.
HEAD_CENTRE_HEIGHT_M = 1.10
#: Offset of each microphone from the head centre along the head's y axis, m (left +).
MIC_OFFSET_M = 0.0875
#: Offset of the camera link from the head centre along the head's x axis, m.
CAMERA_OFFSET_M = 0.095
#: Radius of the robot's footprint on the floor (its base disc), m. Nothing else may
#: stand closer to the robot's vertical axis than this plus the other body's radius.
FOOTPRINT_RADIUS_M = 0.20
