"""The 3D view: a live Meshcat, and a self-contained HTML recording of a run.

``add_meshcat_overlay`` adds the ``MeshcatOverlay`` (reference ghost, dipole axes) next to a
station built with the same Meshcat (whose MeshcatVisualizer draws the SceneGraph geometry: object,
raft, tank, sources).  ``MeshcatRecording`` wraps ``Meshcat.StartRecording`` /
``PublishRecording`` / ``StaticHtml`` so the CLI's ``--html FILE`` writes one file that plays back
in any browser without a server (the page embeds three.js and the animation frames).

The recording's timeline is the simulated time (the player's time scale control speeds it up);
``recording_period_s`` chooses the frame spacing so that a long run stays a few thousand frames.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat

from diagrams.scene_geometry import object_primitives
from eddy_drake import scenario_build
from eddy_drake.atomic_io import atomic_write_text
from eddy_drake.config import Scenario
from systems.meshcat_overlay import MeshcatOverlay

MAX_RECORDED_FRAMES = 2400


def recording_period_s(duration_s: float, *, fastest_s: float = 0.1) -> float:
    """The 3D update period of a run of ``duration_s``: at most ``MAX_RECORDED_FRAMES`` frames."""
    return max(float(fastest_s), float(duration_s) / MAX_RECORDED_FRAMES)


def add_meshcat_overlay(builder, scenario: Scenario, meshcat: Meshcat, station, stack, *, period_s):
    """Adds the ghost of the reference and the dipole axes, fed by the stack and the station."""
    shapes = [(p.name, p.shape, p.pose, p.color) for p in object_primitives(scenario)]
    overlay = builder.AddNamedSystem(
        "meshcat_overlay",
        MeshcatOverlay(
            meshcat,
            shapes,
            scenario_build.source_layout(scenario).positions,
            scenario.sources.max_dipole,
            period_s=period_s,
        ),
    )
    builder.Connect(
        stack.reference.GetOutputPort("desired_state"), overlay.GetInputPort("desired_state")
    )
    builder.Connect(
        station.GetOutputPort("applied_dipole_commands"), overlay.GetInputPort("dipole_commands")
    )
    return overlay


def new_meshcat() -> Meshcat:
    """A Meshcat server on a free local port (prints its URL)."""
    return Meshcat()


def frame_camera(meshcat: Meshcat, scenario: Scenario) -> None:
    """Points the default camera at the workspace from above and to the side."""
    extent = 0.3 if scenario_build.is_planar(scenario) else 0.25
    meshcat.SetCameraPose(np.array([0.9, -1.1, 0.9]) * extent * 1.6, np.array([0.0, 0.0, -0.02]))


class MeshcatRecording:
    """Records everything drawn in ``meshcat`` while active; ``save(path)`` writes the HTML."""

    def __init__(self, meshcat: Meshcat, frames_per_second: float):
        self.meshcat = meshcat
        meshcat.StartRecording(frames_per_second=float(frames_per_second))

    def save(self, path) -> Path:
        self.meshcat.StopRecording()
        self.meshcat.PublishRecording()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(path, self.meshcat.StaticHtml())
        return path
