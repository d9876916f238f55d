"""The shipped FEM responses are found on any machine: their keys do not depend on a float's last bit.

The scrap's shape comes from a principal frame (``eigh``), whose last bits depend on the BLAS
kernel OpenBLAS picks for the processor; the key rounds its floats first (``content_keys``).  These
tests look every shipped response up with the default kernel and with ``OPENBLAS_CORETYPE=
Sandybridge`` (numpy reads it when it loads, hence the subprocesses), check that each file is named
by the key of the inputs its metadata records, and that nudging any of those inputs' floats by a
few units in the last place keeps the key (no input sits on a rounding boundary).
"""

import json
import os
import platform
import subprocess
import sys

import numpy as np
import pytest

from analysis.beyond import rekey_fem_responses
from eddy_drake.physics import fem, object_library
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import load_scenario

SHIPPED_FILES = sorted(fem.SHIPPED_DIR.glob("*.npz"))
#: The block-U scenario's cube, shipped beside the library objects (analysis/beyond/fem_responses.py),
#: and the shape scenarios' objects (their world conductors).
EXTRA_OBJECTS = {"copper_cube_30mm": ({"kind": "box", "size": [0.03, 0.03, 0.03]}, 5.8e7)}
SHAPE_SCENARIOS = (
    "square_cylinder_tank",
    "square_open_box_tank",
    "square_frame_tank",
    "square_crossed_bars_tank",
    "mesh_bracket_tank",
)
EXTRA_OBJECTS.update(
    {name: scenario_build.world_conductor(load_scenario(name)) for name in SHAPE_SCENARIOS}
)

# Run in a fresh interpreter: the keys of every object the package ships a response for.
LOOKUP = """
import json
from eddy_drake.physics import fem, object_library
extra = json.loads({extra!r})
objects = {{name: fem.library_conductor(name) for name in object_library.library_shape_names()}}
objects.update({{name: tuple(value) for name, value in extra.items()}})
print(json.dumps({{
    name: fem.response_path_for_shipping(shape, sigma, 15.0, fem.world_degree(shape),
                                         fem.DEFAULT_MESH).stem
    for name, (shape, sigma) in objects.items()
}}))
"""


def _keys_in_subprocess(coretype: str | None) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_CORETYPE"}
    if coretype is not None:
        env["OPENBLAS_CORETYPE"] = coretype
    script = LOOKUP.format(extra=json.dumps(EXTRA_OBJECTS))
    done = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
    )
    return json.loads(done.stdout.splitlines()[-1])


@pytest.mark.parametrize(
    "coretype",
    [
        None,
        pytest.param(
            "Sandybridge",
            marks=pytest.mark.skipif(
                platform.machine().lower() not in ("x86_64", "amd64"),
                reason="OPENBLAS_CORETYPE=Sandybridge names an x86-64 kernel",
            ),
        ),
    ],
)
@pytest.mark.slow
def test_every_shipped_response_is_found_with_this_blas_kernel(coretype):
    keys = _keys_in_subprocess(coretype)
    assert sorted(keys.values()) == sorted(path.stem for path in SHIPPED_FILES), keys


def test_every_library_object_is_shipped_in_this_process():
    for name in object_library.library_shape_names():
        assert fem.is_shipped(*fem.library_conductor(name)), name


@pytest.mark.parametrize("path", SHIPPED_FILES, ids=lambda path: path.stem)
def test_a_shipped_file_is_named_by_the_key_of_its_inputs(path):
    with np.load(path, allow_pickle=False) as data:
        inputs = rekey_fem_responses.stored_inputs(data)
        recorded = json.loads(str(data["metadata"]))["key"]
    assert fem.key_of_inputs(inputs) == path.stem == recorded


def _nudged(data, steps: int):
    """``data`` with every float moved ``steps`` units in the last place (towards +inf if > 0)."""
    if isinstance(data, dict):
        return {key: _nudged(value, steps) for key, value in data.items()}
    if isinstance(data, list):
        return [_nudged(value, steps) for value in data]
    if isinstance(data, float) and data != 0.0:
        for _ in range(abs(steps)):
            data = float(np.nextafter(data, np.inf if steps > 0 else -np.inf))
    return data


@pytest.mark.parametrize("path", SHIPPED_FILES, ids=lambda path: path.stem)
def test_a_few_ulps_in_any_input_keep_the_key(path):
    with np.load(path, allow_pickle=False) as data:
        inputs = rekey_fem_responses.stored_inputs(data)
    for steps in (-4, -1, 1, 4):
        assert fem.key_of_inputs(_nudged(inputs, steps)) == path.stem, steps


def test_the_shipped_files_need_no_rekeying():
    assert rekey_fem_responses.renames() == {}
