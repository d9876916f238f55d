"""``eddy-drake fem``: precompute an object's FEM responses (``eddy_drake.physics.fem``), or list them.

    eddy-drake fem SCENARIO.yaml|SHAPE.yaml [--scenario-text YAML] [--frequency F [F ...]] [--quiet]
    eddy-drake fem --list

The first form computes what the exact world will ask for: the response of the scenario's object
(its ``object.shape``, each part's material; a library object's real shape) at each ``--frequency``
(default the scenario's ``sources.frequency_hz``), with the world's basis degree and mesh, and
stores each in the user cache (``$EDDY_DRAKE_FEM_CACHE`` or ``~/.cache/eddy_drake/fem``) unless the
package ships it.  A SHAPE.yaml is an ``object`` block alone (``shape: !Cylinder {...}``, optional
``inserts``).  A progress bar with an ETA is drawn on a terminal (``--quiet``: none).  A response
file's name is its key (shape, conductivity, frequency, degree, mesh and code version, floats
rounded), the same on every machine: a cache folder can be copied to another machine and is used
there as it is; each file is checked against its stored key and digest on load.

``--list`` prints the shipped responses and the user cache, one line each: object kind,
conductivity, frequency, basis degree, file size, key, the object (``library/NAME`` for a library
object, ``scenario/NAME`` for a shipped scenario's, else the name it was computed under) and path
(a file that fails its check says so).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from eddy_drake.cli.arguments import UserError
from eddy_drake.scenario.bounded_yaml import load_text, read_text_file
from eddy_drake.scenario.loading import (
    DEFAULT_SCENARIO,
    load_scenario,
    mesh_folder,
    scenario_path,
)
from eddy_drake.scenario.schema import ScenarioError

#: The world's basis degree and mesh are the package's (``fem.world_degree``, ``fem.DEFAULT_MESH``).
LIST_COLUMNS = ("kind", "sigma S/m", "f Hz", "degree", "size", "key", "object", "path")


def add_parser(sub) -> None:
    parser = sub.add_parser(
        "fem",
        help="precompute an object's FEM responses, or list the response cache (--list)",
        description=__doc__.split("\n\n")[0],
    )
    parser.add_argument(
        "source",
        nargs="?",
        default=None,
        help="a scenario (a YAML file or a shipped name), or SHAPE.yaml: an object block alone "
        "(shape: !Cylinder {...})",
    )
    parser.add_argument("--scenario-text", default=None, help="YAML merged over the scenario")
    parser.add_argument(
        "--frequency",
        type=float,
        nargs="+",
        default=None,
        metavar="F",
        help="Hz, one or several (default: the scenario's sources.frequency_hz)",
    )
    parser.add_argument(
        "--list", action="store_true", help="print the shipped and cached responses"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args) -> int:
    if args.list:
        if args.source is not None or args.frequency is not None:
            raise UserError("--list: takes no SCENARIO and no --frequency")
        return list_responses()
    if args.source is None:
        raise UserError("fem: give SCENARIO.yaml or SHAPE.yaml to precompute, or --list")
    scenario = _load(args.source, args.scenario_text)
    frequencies = _frequencies(args.frequency, scenario.sources.frequency_hz)
    conductor = object_conductor(scenario)
    if conductor is None:
        print(
            f"eddy-drake: nothing to precompute: the exact world solves {scenario.object.shape!r} "
            "analytically (spheres)",
            file=sys.stderr,
        )
        return 0
    shape, sigma, name = conductor
    for frequency in frequencies:
        print(precompute(shape, sigma, frequency, name=name, quiet=args.quiet))
    return 0


def _frequencies(given, default: float) -> list[float]:
    values = [float(default)] if given is None else list(given)
    for value in values:
        if not (math.isfinite(value) and value > 0.0):
            raise UserError(f"--frequency: must be finite numbers of Hz > 0 (got {value})")
    return values


def _load(source: str, scenario_text: str | None):
    """The scenario of ``source``; a file whose top level has ``shape`` and no ``object`` is an
    object block (SHAPE.yaml), checked alone (no path, no sources: only the object)."""
    path = scenario_path(source)
    text = read_text_file(path, "scenario")
    raw = load_text(text, str(path))
    if isinstance(raw, dict) and "shape" in raw and "object" not in raw:
        import dataclasses

        from eddy_drake.scenario.loading import merge_scenario_text

        indented = "object:\n" + "".join(f"  {line}\n" for line in text.splitlines())
        scenario = load_scenario(DEFAULT_SCENARIO)
        try:
            scenario = merge_scenario_text(scenario, indented, str(path), mesh_folder(path))
            if scenario_text:
                scenario = merge_scenario_text(scenario, scenario_text)
            scenario.object.check("object")
            scenario = dataclasses.replace(scenario, name=path.stem)
        except ScenarioError as error:
            message = str(error)
            if not message.startswith(str(path)):
                message = f"{path}: {message}"
            raise ScenarioError(message) from None
        return scenario
    return load_scenario(path, scenario_text=scenario_text)


def object_conductor(scenario):
    """(shape, conductivity, name) of the FEM conductor the exact world solves for the scenario's
    object (whatever its ``truth_model``), or None for spheres."""
    import dataclasses

    from eddy_drake.physics import fem
    from eddy_drake.scenario import build

    exact = dataclasses.replace(
        scenario, object=dataclasses.replace(scenario.object, truth_model="exact")
    )
    name = build.library_name(exact)
    if name is not None:
        shape, sigma = fem.library_conductor(name) or (None, None)
        return None if shape is None else (shape, sigma, name)
    conductor = build.world_conductor(exact)
    return None if conductor is None else (*conductor, scenario.name)


def precompute(shape, sigma: float, frequency_hz: float, *, name: str, quiet: bool = False) -> str:
    """Makes sure the world's response of (shape, sigma) at ``frequency_hz`` is shipped or cached;
    returns one line saying which, and where."""
    from eddy_drake.physics import fem

    degree = fem.world_degree(shape)
    stored = fem.stored_response(shape, sigma, frequency_hz, degree)
    where = f"{name} at {frequency_hz:g} Hz (degree {degree}, key {stored.key})"
    if stored.response is not None:
        return f"{where}: {stored.origin}, {stored.path}"
    try:  # missing, or a damaged cache file (response() warns and recomputes it)
        fem.check_resolvable(shape)
    except ValueError as error:  # the feature, named as in the object block
        raise UserError(f"object.{error}") from None
    progress = False if quiet else None
    try:
        result = fem.response(
            shape, sigma, frequency_hz=frequency_hz, degree=degree, progress=progress, name=name
        )
    except fem.ResponseFileError as error:
        raise UserError(str(error)) from None
    seconds = result.metadata.get("setup_seconds", 0.0) + result.metadata.get("solve_seconds", 0.0)
    return f"{where}: computed in {seconds:.0f} s, {stored.path}"


def list_responses(stream=None) -> int:
    """Prints the shipped responses and the user cache (``LIST_COLUMNS``)."""
    from eddy_drake.physics import fem

    stream = sys.stdout if stream is None else stream
    rows = []
    names = _KnownObjects()
    for folder, origin in ((fem.SHIPPED_DIR, "shipped"), (fem.cache_dir(), "cache")):
        for path in sorted(Path(folder).glob("*.npz")) if Path(folder).is_dir() else []:
            rows.append(_row(path, origin, names))
    widths = [max(len(str(r[k])) for r in [LIST_COLUMNS, *rows]) for k in range(len(LIST_COLUMNS))]
    for row in [LIST_COLUMNS, *rows]:
        print(
            "  ".join(str(v).ljust(w) for v, w in zip(row, widths, strict=True)).rstrip(),
            file=stream,
        )
    print(f"{len(rows)} responses; user cache {fem.cache_dir()}", file=stream)
    return 0


class _KnownObjects:
    """The object of a response key: the library's objects and the shipped scenarios' (their keys
    at each frequency asked for, computed once per frequency)."""

    def __init__(self):
        self._by_frequency: dict[float, dict[str, str]] = {}

    def _objects(self):
        from eddy_drake.physics import fem, object_library
        from eddy_drake.scenario.loading import SCENARIO_DIR

        for name in object_library.library_shape_names():
            yield f"library/{name}", fem.library_conductor(name)
        for path in sorted(SCENARIO_DIR.glob("*.yaml")):
            try:
                conductor = object_conductor(load_scenario(path))
            except (ScenarioError, ValueError, OSError):
                continue  # a scenario that does not load names nothing here
            if conductor is not None and _library_name(conductor) is None:
                yield f"scenario/{path.stem}", conductor[:2]

    def name(self, key: str, frequency_hz: float) -> str | None:
        from eddy_drake.physics import fem

        frequency_hz = round(float(frequency_hz), 9)
        if frequency_hz not in self._by_frequency:
            known: dict[str, str] = {}
            for name, (shape, sigma) in self._objects():  # the first name of a shared key
                key_ = fem.response_key(shape, sigma, frequency_hz, fem.world_degree(shape))
                known.setdefault(key_, name)
            self._by_frequency[frequency_hz] = known
        return self._by_frequency[frequency_hz].get(key)


def _library_name(conductor) -> str | None:
    """The library name ``object_conductor`` returned (its third item), or None for a scenario's
    own shape (named by the scenario)."""
    from eddy_drake.physics import object_library

    name = conductor[2]
    return name if name in object_library.library_shape_names() else None


def _row(path: Path, origin: str, names: _KnownObjects) -> tuple:
    from eddy_drake.physics import fem

    size = f"{path.stat().st_size / 1024:.0f} KiB"
    try:
        result = fem.load_response(path)
    except fem.ResponseFileError as error:
        reason = str(error).split(": ", 1)[-1]
        unusable = f"{path} ({origin}; unusable: {reason})"
        return ("?", "?", "?", "?", size, path.stem, "?", unusable)
    kind = result.metadata.get("shape", {}).get("kind", "?")
    sigma = result.metadata.get("conductivity")
    sigma = "?" if sigma is None else f"{float(sigma):.3g}"
    known = names.name(path.stem, result.frequency_hz)
    label = known or result.metadata.get("name") or "-"
    return (
        kind,
        sigma,
        f"{result.frequency_hz:g}",
        str(result.degree),
        size,
        path.stem,
        str(label).replace(" ", "_"),  # one column
        f"{path} ({origin})",
    )
