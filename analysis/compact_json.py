"""Rounding for the results JSON files: every float to 5 significant digits keeps them small."""

from __future__ import annotations


def compact(value):
    """``value`` with every float rounded to 5 significant digits, through dicts, lists, tuples."""
    if isinstance(value, float):
        return float(f"{value:.5g}")
    if isinstance(value, dict):
        return {key: compact(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [compact(item) for item in value]
    return value
