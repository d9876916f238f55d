"""The 3D view: SceneGraph geometry on the station's plant, the Meshcat overlay, and the
self-contained HTML recording opened in a real headless Chromium."""

import base64
import re
import shutil
import subprocess

import cv2
import numpy as np
import pytest
from pydrake.geometry import Role

from eddy_drake.cli import main as cli
from eddy_drake.diagrams.replay import record_simulated_video
from eddy_drake.diagrams.scene_geometry import object_primitives, world_primitives
from eddy_drake.diagrams.station import MakeEddyStation
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import load_scenario

CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--use-gl=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--window-size=800,600",
    "--virtual-time-budget=8000",
]


def _chromium():
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _commands(html: str) -> list[dict]:
    """The Meshcat commands a StaticHtml page embeds (msgpack in base64 data URLs)."""
    msgpack = pytest.importorskip("msgpack")
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)', html)
    return [msgpack.unpackb(base64.b64decode(b), raw=False, strict_map_key=False) for b in blobs]


def _animation_tracks(html: str) -> dict[str, dict[str, list]]:
    """{path: {track name: keys}} of the page's recorded animation."""
    tracks = {}
    for command in _commands(html):
        if command.get("type") == "set_animation":
            for animation in command["animations"]:
                clip = animation["clip"]
                tracks[animation["path"]] = {t["name"]: t["keys"] for t in clip["tracks"]}
    return tracks


def _illustration_names(station):
    context = station.CreateDefaultContext()
    query = station.GetOutputPort("query_object").Eval(context)
    inspector = query.inspector()
    return {inspector.GetName(g) for g in inspector.GetAllGeometryIds(Role.kIllustration)}


def test_the_station_registers_the_object_tank_and_sources_as_scene_graph_geometry():
    scenario = load_scenario("square_copper_tank")
    names = _illustration_names(MakeEddyStation(scenario))
    # The plant scopes a body's geometry names by model instance.
    bare = {name.split("::")[-1] for name in names}
    assert {"sphere_0", "raft", "wall_px", "wall_ny", "floor", "water"} <= bare
    assert {f"source_{k}" for k in range(4)} <= bare
    assert len(names) == len(object_primitives(scenario)) + len(world_primitives(scenario))


def test_a_library_object_is_drawn_as_its_real_shape_not_its_sphere_lattice():
    scenario = load_scenario(
        "square_copper_tank",
        scenario_text="object: {shape: !Library {name: aluminum_box}, truth_model: fea}",
    )
    prims = [p for p in object_primitives(scenario) if p.name != "raft"]
    lattice = scenario_build.rigid_object(scenario).spheres
    assert len(prims) == 5 and len(lattice) != 5  # the open box's five plates
    sizes = sorted(max(p.shape.size()) for p in prims)
    assert sizes[-1] == pytest.approx(0.08)  # the box's 8 cm side
    # 6-DOF: no tank walls, one cube per source.
    six = load_scenario("regulate_6dof_3_sources")
    assert [p.name for p in world_primitives(six)] == ["source_0", "source_1", "source_2"]


@pytest.fixture(scope="module")
def recorded_page(tmp_path_factory):
    out = tmp_path_factory.mktemp("view")
    html = out / "view.html"
    code = cli.main(
        [
            "simulate",
            "square_copper_tank",
            "--duration",
            "12",
            "--out",
            str(out),
            "--html",
            str(html),
        ]
    )
    assert code == 0
    return html


@pytest.mark.slow  # seconds of CPU: the full suite runs it, the fast tier stays short
def test_the_html_recording_is_self_contained_and_holds_the_frames(recorded_page):
    html = recorded_page.read_text()
    # No external scripts, styles or fetches: it plays from a file without a network.
    assert not re.search(r"<script[^>]*\bsrc\s*=", html)
    assert not re.search(r"<link[^>]*\bhref\s*=", html)
    assert "<script" in html
    tracks = _animation_tracks(html)
    # The object (SceneGraph, via MeshcatVisualizer) moves in 0.1 s frames over 12 s.
    object_keys = tracks["/drake/station/object"][".position"]
    assert len(object_keys) == pytest.approx(121, abs=2)
    positions = np.array([key["value"] for key in object_keys])
    assert np.ptp(positions, axis=0).max() > 0.0  # it moves
    # The reference ghost and the dipole axes are recorded too.
    assert len(tracks["/overlay/reference"][".position"]) == len(object_keys)
    visible = np.array(
        [[k["value"] for k in tracks[f"/overlay/dipole_axis_{i}"][".visible"]] for i in range(4)]
    )
    # One source at a time (§4): never two arrows shown in one frame, and some arrow shown.
    assert visible.sum(axis=0).max() == 1


@pytest.mark.slow
def test_the_recording_renders_in_headless_chromium(recorded_page, tmp_path):
    browser = _chromium()
    if browser is None:
        pytest.skip("chromium is not installed (.ci/run installs it with apt-get when it can)")
    shot = tmp_path / "shot.png"
    subprocess.run(
        [
            browser,
            *CHROMIUM_FLAGS,
            f"--user-data-dir={tmp_path / 'profile'}",
            f"--screenshot={shot}",
        ]
        + [recorded_page.as_uri()],
        check=True,
        timeout=180,
        capture_output=True,
    )
    image = cv2.imread(str(shot))
    assert image is not None and image.shape[:2] == (600, 800)
    assert image.std() > 10.0  # not a blank page
    # The copper sphere (the object's colour, BGR) is on screen: the scene was rendered by WebGL,
    # not just the page's background and controls.
    b, g, r = (image[..., k].astype(int) for k in range(3))
    copper = (r > 150) & (r - g > 50) & (g - b > 25)
    assert copper.sum() > 200


@pytest.mark.slow
def test_replay_writes_a_recording_of_the_tracked_video(tmp_path):
    scenario = load_scenario("square_copper_tank")
    frames = 20
    poses = np.tile(scenario_build.initial_pose(scenario), (frames, 1))
    poses[:, 0] = np.linspace(0.0, 0.02, frames)
    video = record_simulated_video(
        tmp_path / "moving.avi", poses, frame_rate_hz=10.0, scenario=scenario
    )
    html = tmp_path / "replay.html"
    code = cli.main(["replay", str(video), "--out", str(tmp_path / "out"), "--html", str(html)])
    assert code == 0
    tracks = _animation_tracks(html.read_text())
    ghost = np.array([k["value"] for k in tracks["/replay/ghost"][".position"]])
    # The raw detections (ghost) follow the video's 2 cm move along x (three.js: x stays x).
    assert len(ghost) == frames
    np.testing.assert_allclose(ghost[:, 0], poses[:, 0], atol=1e-3)
    assert len(tracks["/replay/object"][".position"]) >= frames - 2
