"""The suite tests the checkout it sits in: refuse to run against another tree's install."""

from pathlib import Path

import eddy_drake.diagrams
import eddy_drake.systems

CHECKOUT = Path(__file__).resolve().parents[1]


def pytest_configure(config):
    for package in (eddy_drake, eddy_drake.systems, eddy_drake.diagrams):
        folder = Path(package.__file__).resolve().parent
        if CHECKOUT not in folder.parents:
            raise RuntimeError(
                f"{package.__name__} is imported from {folder}, not from this checkout "
                f"({CHECKOUT}): run 'python -m pip install -e .' here first"
            )
