"""Colours and light of the simulated world, chosen for the vision module's HSV thresholds.

The light comes from straight above, like the camera, so each ball is shaded symmetrically
about its centre (the blob centroid stays on the projected centre), and ambient plus diffuse
never exceed 1 so no channel clips: a clipped channel would shift the balls' hue.
"""

from __future__ import annotations

FINGERTIP_RGBA = (1.0, 0.5, 0.0, 1.0)  # HSV hue 30 deg, saturation 1
OBJECT_RGBA = (1.0, 0.4, 0.7, 1.0)  # HSV hue 330 deg, saturation 0.6
TABLE_RGBA = (1.0, 1.0, 1.0, 1.0)
BACKPLANE_RGBA = (0.55, 0.55, 0.55, 1.0)

LIGHT_DIRECTION = (0.0, 0.0, 1.0)  # towards the light: overhead
LIGHT_AMBIENT = 0.6
LIGHT_DIFFUSE = 0.4
LIGHT_SPECULAR = 0.0  # a white highlight would wash the hue out of the balls' centres
