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
from pydrake.common.eigen_geometry import Quaternion
from pydrake.geometry import Meshcat, MeshcatParams, Rgba
from pydrake.math import RigidTransform, RotationMatrix

from eddy_drake.common.atomic_io import atomic_write_text
from eddy_drake.diagrams.scene_geometry import object_primitives, world_primitives
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.schema import Scenario
from eddy_drake.systems.meshcat_overlay import MeshcatOverlay
from eddy_drake.systems.thrust_arrow import ThrustArrow

MAX_RECORDED_FRAMES = 2400


def recording_period_s(duration_s: float, *, fastest_s: float = 0.1) -> float:
    """The 3D update period of a run of ``duration_s``: at most ``MAX_RECORDED_FRAMES`` frames."""
    return max(float(fastest_s), float(duration_s) / MAX_RECORDED_FRAMES)


def add_meshcat_overlay(builder, scenario: Scenario, meshcat: Meshcat, station, stack, *, period_s):
    """Adds the ghost of the reference and the dipole axes, fed by the stack and the station
    (and, with a servicer's thrusters, the thrust arrow: ``ThrustArrow``)."""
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
    if station.HasOutputPort("thruster_wrench"):  # a servicer with thrusters: draw the thrust
        thrusters = scenario.servicer.thrusters
        max_force = float(np.linalg.norm(thrusters.max_force))
        # The smallest force a thruster fires: its minimum impulse bit over the period.
        smallest = thrusters.minimum_impulse_bit / thrusters.period_s
        arrow = builder.AddNamedSystem(
            "thrust_arrow",
            ThrustArrow(
                meshcat,
                scenario.servicer.center_of_mass,
                max_force,
                min_force=smallest if 0.0 < smallest < max_force else None,
                period_s=period_s,
            ),
        )
        builder.Connect(
            station.GetOutputPort("thruster_wrench"), arrow.GetInputPort("thruster_wrench")
        )
        builder.Connect(
            station.GetOutputPort("servicer_state"), arrow.GetInputPort("servicer_state")
        )
    return overlay


#: The interface Meshcat's server listens on: loopback only.  Drake's default host, "localhost",
#: listens on every interface ("::"); open the page from another machine through an SSH tunnel.
MESHCAT_HOST = "127.0.0.1"


def new_meshcat() -> Meshcat:
    """A Meshcat server on a free local port of the loopback interface (prints its URL)."""
    params = MeshcatParams()
    params.host = MESHCAT_HOST
    return Meshcat(params)


def frame_camera(meshcat: Meshcat, scenario: Scenario) -> None:
    """Points the default camera at the workspace from above and to the side, and hides the
    1 m grid and axes (the workspace is a few cm)."""
    extent = 2 * scenario.tank.half_width_x if scenario_build.is_planar(scenario) else 0.25
    meshcat.SetCameraPose(np.array([0.55, -0.75, 0.75]) * extent, np.array([0.0, 0.0, -0.03]))
    meshcat.SetProperty("/Grid", "visible", False)
    meshcat.SetProperty("/Axes", "visible", False)


def record_poses(
    meshcat: Meshcat, scenario: Scenario, times, poses, ghost_poses=None, *, prefix="replay"
) -> None:
    """Draws the scene (``world_primitives``) and the object at ``poses`` (n, 7: [p, q]) at
    ``times`` (n,) s into the recording (the video replay has no plant to visualise); rows with a
    NaN are skipped.  ``ghost_poses`` (n, 7), if given, are drawn as a translucent copy."""
    for prim in world_primitives(scenario):
        meshcat.SetObject(f"/{prefix}/world/{prim.name}", prim.shape, prim.color)
        meshcat.SetTransform(f"/{prefix}/world/{prim.name}", prim.pose)
    layers = [("object", poses, 1.0)]
    if ghost_poses is not None:
        layers.append(("ghost", ghost_poses, 0.3))
    for layer, _, alpha in layers:
        for prim in object_primitives(scenario):
            c = prim.color
            path = f"/{prefix}/{layer}/{prim.name}"
            meshcat.SetObject(path, prim.shape, Rgba(c.r(), c.g(), c.b(), c.a() * alpha))
            meshcat.SetTransform(path, prim.pose)
    for layer, values, _ in layers:
        values = np.asarray(values, dtype=float)
        for time, pose in zip(np.asarray(times, dtype=float), values, strict=True):
            if not np.all(np.isfinite(pose)):
                continue
            rotation = RotationMatrix(Quaternion(pose[3:7] / np.linalg.norm(pose[3:7])))
            meshcat.SetTransform(
                f"/{prefix}/{layer}",
                RigidTransform(rotation, pose[0:3]),
                time_in_recording=float(time),
            )


class MeshcatRecording:
    """Records everything drawn in ``meshcat`` while active; ``save(path)`` writes the HTML."""

    def __init__(self, meshcat: Meshcat, frames_per_second: float, *, live: bool = True):
        self.meshcat = meshcat
        meshcat.StartRecording(
            frames_per_second=float(frames_per_second), set_visualizations_while_recording=live
        )

    def publish(self) -> None:
        """Stops recording and sends the animation to the open browsers (the player controls)."""
        self.meshcat.StopRecording()
        self.meshcat.PublishRecording()

    def save(self, path) -> Path:
        """Publishes the recording and writes the self-contained page to ``path``."""
        self.publish()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(path, self.meshcat.StaticHtml())
        return path
