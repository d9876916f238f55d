"""Renames and seals the shipped FEM responses under their current key, numbers untouched.

No equation of the paper.  A response file is named by the key of the inputs it was computed from
(``fem.key_of_inputs``), which its metadata records (shape, conductivity, degree, mesh, code; the
frequency is its own field), and carries that key and the digest of its arrays (``content_keys.seal_arrays``,
checked on every load).  When the key's definition changes (its floats are now rounded, so that a
computed shape such as the scrap's has one key on every machine), or a file lacks its key and
digest, this rewrites it: the ``key`` field of its metadata becomes the key, the file takes the
key's name, every array (the response's numbers) is written back as loaded, and the key and the
digest are added.  It also points the records of ``analysis/beyond/results/fem_responses.json`` at
the renamed files.

    python -m analysis.beyond.rekey_fem_responses [--check]

``--check`` only lists what would change (exit status 1 if anything would).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from eddy_drake.common import content_keys
from eddy_drake.common.atomic_io import atomic_save_npz, atomic_write_text
from eddy_drake.physics import fem

RESULTS = Path(__file__).resolve().parent / "results" / "fem_responses.json"


def stored_inputs(data) -> dict:
    """The inputs a response file was computed from, as its metadata records them."""
    metadata = json.loads(str(data["metadata"]))
    return {
        "shape": metadata["shape"],
        "conductivity": metadata["conductivity"],
        "frequency_hz": float(data["frequency_hz"]),
        "degree": int(data["degree"]),
        "mesh": metadata["mesh"],
        "code": metadata["code"],
    }


def renames(folder: Path = fem.SHIPPED_DIR) -> dict[Path, str]:
    """{file: its inputs' current key} of every response file in ``folder`` named otherwise or not
    sealed with that key."""
    out = {}
    for path in sorted(folder.glob("*.npz")):
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
        key = fem.key_of_inputs(stored_inputs(arrays))
        if key != path.stem or content_keys.read_sealed_npz(path, key)[1] is not None:
            out[path] = key
    return out


def rekey(path: Path, key: str) -> Path:
    """Writes ``path``'s arrays under ``key`` (metadata's ``key`` field replaced; the key and the
    digest added) and removes ``path`` if that is another name."""
    with np.load(path, allow_pickle=False) as data:
        arrays = {name: data[name] for name in data.files}
    metadata = json.loads(str(arrays["metadata"]))
    metadata["key"] = key
    arrays["metadata"] = np.array(json.dumps(metadata, sort_keys=True))
    target = path.with_name(f"{key}.npz")
    atomic_save_npz(target, **content_keys.seal_arrays(arrays, key))
    if target != path:
        path.unlink()
    return target


def _update_records(moved: dict[str, str]) -> None:
    """The results' ``file`` entries: the new names, in the package's current folder."""
    if not RESULTS.exists():
        return
    text = RESULTS.read_text()
    updated = text.replace('"eddy_drake/fem_responses/', '"eddy_drake/physics/fem_responses/')
    for old, new in moved.items():
        updated = updated.replace(f"/{old}.npz", f"/{new}.npz")
    if updated != text:
        atomic_write_text(RESULTS, updated)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--check", action="store_true", help="list what would change, write nothing"
    )
    args = parser.parse_args(argv)
    pending = renames()
    for path, key in pending.items():
        print(f"{path.name} -> {key}.npz")
    if args.check:
        return 1 if pending else 0
    moved = {path.stem: rekey(path, key).stem for path, key in pending.items()}
    _update_records(moved)
    return 0


if __name__ == "__main__":
    sys.exit(main())
