"""An output folder that a run never loses a user's file in: a manifest of what eddy-drake wrote.

No equation of the paper; this is plumbing for every command that writes files (``simulate``,
``demo``, ``place``, ``replay``, ``diagram``, the analysis scripts).

Each folder a command writes into holds ``.eddy-drake-manifest.json``: for every file a command
wrote there, its SHA-256 (or ``null`` while the run that is writing it has not finished it).  Before a
run starts, ``OutputFolder`` checks, and refuses with ``OutputPathError`` (one line naming the path):

* ``--out`` that is a file, or that cannot be created or written to (a probe file is created and
  removed, so a read-only or virtual folder such as ``/proc/sys`` is refused before the run);
* an output's name taken by a directory;
* an output's name taken by a file the manifest does not list, or whose content is no longer what
  eddy-drake wrote (the user replaced or edited it): never overwritten;
* a folder that holds the run's own input (``simulate scenario.yaml --out .`` in its folder): the
  run would replace the input with its resolved dump;
* a manifest that is not one (unreadable JSON, wrong layout): eddy-drake did not write it.

``clear`` then removes only the listed files of this run's names (so a killed run leaves no file
that looks like a result) and marks them pending; ``written`` records each file's digest once it is
complete.  A file whose name the user gave explicitly (``diagram --out notes.png``) may be
overwritten: the user named it; its companions (``notes.dot``) may not.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from eddy_drake.common.atomic_io import atomic_write_json
from eddy_drake.common.content_keys import file_sha256

MANIFEST_NAME = ".eddy-drake-manifest.json"
#: The manifest's layout version.
MANIFEST_FORMAT = 1


class OutputPathError(ValueError):
    """An output path that cannot be used safely; the message names it (one line)."""


def read_manifest(folder: str | os.PathLike) -> dict[str, str | None]:
    """{file name: SHA-256 or None (pending)} of ``folder``'s manifest ({} without one); raises
    ``OutputPathError`` for a manifest file that is not an eddy-drake manifest."""
    path = Path(folder) / MANIFEST_NAME
    if not path.exists():
        return {}
    try:
        data = json.loads(path.read_bytes()[: 1 << 22])
        files = data["files"]
        if data.get("format") != MANIFEST_FORMAT or not isinstance(files, dict):
            raise ValueError("layout")
        if not all(
            isinstance(name, str) and (value is None or isinstance(value, str))
            for name, value in files.items()
        ):
            raise ValueError("entries")
    except (OSError, ValueError, KeyError, TypeError, UnicodeDecodeError):
        raise OutputPathError(
            f"--out: {str(path)!r} is not an eddy-drake manifest (remove it, or choose another "
            "folder)"
        ) from None
    return dict(files)


def _write_manifest(folder: Path, files: dict[str, str | None]) -> None:
    atomic_write_json(folder / MANIFEST_NAME, {"format": MANIFEST_FORMAT, "files": files})


def _is_inside(path: Path, folder: Path) -> bool:
    return path.parent == folder


class OutputFolder:
    """The folder ``path`` checked for the files ``names`` (made if missing).

    Args:
        path: the output folder (``--out``).
        names: the file names the run writes there.
        inputs: the run's input files (scenario, video, spec): refused when one sits in ``path``.
        explicit: the names among ``names`` the user gave explicitly (may replace a user's file).
        flag: how the error names the folder (``--out`` by default).
    Raises:
        OutputPathError: any problem (module docstring), before anything is written.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        names: Iterable[str],
        *,
        inputs: Iterable[str | os.PathLike | None] = (),
        explicit: Iterable[str] = (),
        flag: str = "--out",
    ):
        self.path = Path(path)
        self.names = tuple(dict.fromkeys(names))
        self.explicit = frozenset(explicit)
        self.flag = flag
        self._ensure_folder()
        folder = self.path.resolve()
        for source in inputs:
            if source is None:
                continue
            with contextlib.suppress(OSError):
                source_path = Path(source).resolve()
                if source_path.is_file() and _is_inside(source_path, folder):
                    raise OutputPathError(
                        f"{flag}: {str(self.path)!r} holds this run's input {str(source)!r}; "
                        "the run's files would replace it: choose another folder"
                    )
        self.manifest = read_manifest(self.path)
        for name in self.names:
            self._check_name(name)

    def _ensure_folder(self) -> None:
        if self.path.exists() and not self.path.is_dir():
            raise OutputPathError(
                f"{self.flag}: cannot create the folder {str(self.path)!r}: it is a file, not a "
                "directory"
            )
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            reason = error.strerror or type(error).__name__
            raise OutputPathError(
                f"{self.flag}: cannot create the folder {str(self.path)!r} ({reason})"
            ) from None
        try:
            # Creating and removing a file is the only test of writability that holds everywhere
            # (os.access says yes for root on a read-only mount and on /proc/sys).
            descriptor, probe = tempfile.mkstemp(dir=self.path, prefix=".eddy-drake-probe.")
            os.close(descriptor)
            os.unlink(probe)
        except OSError as error:
            reason = error.strerror or type(error).__name__
            raise OutputPathError(
                f"{self.flag}: cannot write into {str(self.path)!r} ({reason})"
            ) from None

    def _check_name(self, name: str) -> None:
        target = self.path / name
        if target.is_dir():
            raise OutputPathError(
                f"{self.flag}: {str(target)!r} is a directory where the output file {name!r} goes"
            )
        if not target.exists() and not target.is_symlink():
            return
        if name in self.explicit:
            return
        if name not in self.manifest:
            raise OutputPathError(
                f"{self.flag}: {str(target)!r} exists and was not written by eddy-drake; it would "
                "be replaced: move it, or choose another folder"
            )
        recorded = self.manifest[name]
        if recorded is not None and (target.is_symlink() or file_sha256(target) != recorded):
            raise OutputPathError(
                f"{self.flag}: {str(target)!r} was changed since eddy-drake wrote it; it would be "
                "replaced: move it, or choose another folder"
            )

    def __truediv__(self, name: str) -> Path:
        return self.path / name

    def clear(self) -> None:
        """Removes the previous run's files of this run's names and marks them pending (written
        by this run): a run killed from here on leaves none of them."""
        for name in self.names:
            self._check_name(name)  # the folder may have changed since the check
            if name in self.manifest:  # an explicit name is replaced atomically when written
                with contextlib.suppress(FileNotFoundError):
                    (self.path / name).unlink()
            self.manifest[name] = None
        _write_manifest(self.path, self.manifest)

    def written(self, *names: str) -> None:
        """Records the digests of the finished files ``names`` in the manifest."""
        for name in names:
            if name not in self.names:
                raise ValueError(f"name: {name!r} is not one of this folder's outputs")
            self.manifest[name] = file_sha256(self.path / name)
        _write_manifest(self.path, self.manifest)
