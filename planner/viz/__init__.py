"""Visualisation of planned motions: Meshcat scenes exported as self-contained HTML.

:mod:`planner.viz.animation` builds the scene (robot geometry, waypoints, end-effector path,
camera) and the animation of a timed joint trajectory, with no browser and no Meshcat server.
"""

from __future__ import annotations

from planner.viz.animation import (
    OfflineWindow,
    animation_html,
    read_trajectory_csv,
    write_animation,
)

__all__ = ["OfflineWindow", "animation_html", "read_trajectory_csv", "write_animation"]
