"""``eddy-drake reproduce [--quick] --out DIR``: every experiment script of analysis/, one after another.

The scripts of ``paper/``, ``beyond/`` and ``sensitivity/`` run in the order of ``SCRIPTS`` (a later
one may read an earlier one's JSON), the table against the paper (``findings/``) last.  Each script writes its PNG and JSON into ``DIR`` and its trials into ``DIR/sweeps/<script>/`` (so a
rerun resumes: finished trials are reused); ``DIR/reproduce.json`` lists each script's status, wall
time, CPU time (user + system of this process and of its finished worker processes, and the
workers' part of it: on a shared machine the wall time says little, the CPU time is what an idle
machine would need) and the load average before and after it.  A script that fails is reported and the others still run.  The
benchmarks (``benchmarks/``) are not part of it (they time the machine, not the method).

    python -m analysis.reproduce [--quick] --out DIR [--workers 2] [--executor local|dask|ray]
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import resource
import sys
import time
import traceback
from pathlib import Path

from eddy_drake.common.atomic_io import atomic_write_json

#: (script's module below analysis/, runs trials through the sweep runner (so it gets reproduce's --workers, --executor and
#: --address), extra arguments of the full run).  A script's trials that an earlier script of the same
#: OUT already ran (the same key) are copied from its sweep folder, not run again
#: (``analysis.common.runner.run_trials``).
SCRIPTS = (
    ("paper.fig3_continuous_model", False, []),
    ("paper.model_comparison_table", False, []),
    ("beyond.exact_sphere_comparison", False, []),
    ("beyond.exact_validation", False, []),
    ("beyond.fem_validation", False, []),
    ("beyond.close_sources", False, []),
    ("sensitivity.frame_loop_study", False, []),
    ("sensitivity.tracker_window_study", True, []),
    ("paper.fig6_model_comparison", True, []),
    ("paper.fig7_loss_landscape", True, []),
    ("paper.fig8_sysid_robustness", True, []),
    ("paper.fig9_adaptive_spheres", True, []),
    ("sensitivity.reexamine_identification", True, []),
    ("paper.fig13_sources_6dof", True, []),
    ("paper.fig14_nonspherical", True, []),
    # The full §5.8 run compares against the §5.7 run just made in the same folder.
    ("paper.fig21_slower", True, ["--original", "{out}/fig14_nonspherical.json"]),
    ("beyond.faults", True, []),
    ("beyond.detumble", True, []),
    ("sensitivity.identifiability", True, []),
    ("sensitivity.time_scaling", True, []),
    # The sensitivity studies of the objects (read the faults.json written just above).
    ("sensitivity.reexam_objects", True, []),
    # The iron boxes with a conducting insert (its shipped response; --solve recomputes it).
    ("beyond.iron_conducting", True, []),
    ("beyond.detumble_fast", True, []),
    ("beyond.servicer", True, []),
    ("beyond.near_field", True, []),
    ("beyond.superposition_closed_loop", True, []),
    ("beyond.power_pareto", True, []),
    ("beyond.known_shape", True, []),
    ("beyond.shape_seed", True, []),
    ("beyond.tensor_order", False, []),
    # Every library object under every model of the object (reuses the two scripts' trials).
    ("beyond.model_grid", True, []),
    # Its superposed seeded tensor at order 2, where order 1 misses the goals.
    ("beyond.superposed_tensor_order", True, []),
    ("beyond.authority", False, []),
    ("beyond.authority_supply", False, []),
    ("beyond.placement", True, []),
    # Last: the table against the paper rendered from the JSON the scripts above just wrote
    # (OUT/results_against_paper.md), and the docs page regenerated from the committed JSON.
    ("findings.results_against_paper", False, []),
)
#: The scripts' names (``--only``, the keys of ``reproduce.json``) and their modules.
MODULES = {module.rsplit(".", 1)[-1]: module for module, _, _ in SCRIPTS}
NAMES = list(MODULES)

#: The modules of analysis/ with a ``main`` that are not run, and why (besides ``benchmarks/``,
#: which time the machine, and the findings modules, read by ``results_against_paper``).
NOT_RUN = {
    "reproduce": "this runner",
    "beyond.fem_responses": "computes the shipped FEM data (eddy_drake/physics/fem_responses/) "
    "that the exact world of every script above loads (a long FEM solve per object); its FEM "
    "path is exercised by exact_validation --quick",
    "beyond.rekey_fem_responses": "renames the shipped FEM files when the definition of their "
    "key changes (the numbers stay); it computes nothing",
    "beyond.make_bracket_mesh": "writes the shipped bracket mesh (eddy_drake/scenario/meshes/) "
    "that mesh_bracket_tank loads; it measures nothing (tests/scenario/test_mesh_scenario.py "
    "checks the shipped file against it)",
}


def _process_cpu_seconds(pid: int) -> float:
    """User + system CPU time of a live process (Linux ``/proc``; 0 where there is none)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def cpu_seconds() -> tuple[float, float]:
    """User + system CPU time of this process, and of its worker processes: those joined already
    (``RUSAGE_CHILDREN``) and the shared local pool's live ones (``sweep.shared_pool_pids``).
    Dask's and Ray's workers are not counted."""
    from eddy_drake.runs.sweep import shared_pool_pids

    own = resource.getrusage(resource.RUSAGE_SELF)
    joined = resource.getrusage(resource.RUSAGE_CHILDREN)
    live = sum(_process_cpu_seconds(pid) for pid in shared_pool_pids())
    return own.ru_utime + own.ru_stime, joined.ru_utime + joined.ru_stime + live


def reproduce(
    out: Path,
    *,
    quick: bool = False,
    only: list[str] | None = None,
    executor: str = "local",
    workers: int = 2,
    address: str | None = None,
) -> int:
    """Runs the scripts (``only`` a subset); returns 0 if all succeeded, else 1."""
    from eddy_drake.runs.sweep import SweepError, code_revision, shared_local_pool

    unknown = sorted(set(only or ()) - set(NAMES))
    if unknown:
        raise SweepError(f"--only: unknown experiment {unknown[0]!r} (known: {NAMES})")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    record = {
        "quick": quick,
        "executor": executor,
        "workers": workers,
        "cpu_count": os.cpu_count(),
        "code": code_revision(),
        "scripts": {},
    }
    # The scripts' local sweeps share one pool of workers (renewed every few trials as before):
    # each sweep starting its own would cost the workers' start-up once per sweep.
    shared = shared_local_pool() if executor == "local" else contextlib.nullcontext()
    with shared:
        for module, has_trials, full_extra in SCRIPTS:
            name = module.rsplit(".", 1)[-1]
            if only and name not in only:
                continue
            argv = ["--out", str(out)]
            if quick:
                argv.append("--quick")
            else:
                argv += [a.format(out=out) for a in full_extra]
            if has_trials:
                argv += ["--workers", str(workers), "--executor", executor]
                if address:
                    argv += ["--address", address]
            print(f"== {name} {' '.join(argv)}", flush=True)
            load_before = os.getloadavg()[0]
            cpu_start = cpu_seconds()
            start = time.perf_counter()
            try:
                importlib.import_module(f"analysis.{module}").main(argv)
                status = "ok"
            except Exception:  # one broken experiment must not stop the others
                traceback.print_exc()
                status = "failed: " + traceback.format_exc().strip().splitlines()[-1]
            wall = time.perf_counter() - start
            own, workers_cpu = (b - a for a, b in zip(cpu_start, cpu_seconds(), strict=True))
            cpu = own + workers_cpu
            record["scripts"][name] = {
                "status": status,
                "wall_s": round(wall, 1),
                "cpu_s": round(cpu, 1),
                # of which the local pool's workers (in parallel), the rest this process (serial)
                "cpu_workers_s": round(workers_cpu, 1),
                # 1-minute load average before and after: what else the machine was running
                "load_1min": [round(load_before, 1), round(os.getloadavg()[0], 1)],
                "argv": argv,
            }
            print(f"== {name}: {status} in {wall:.0f} s ({cpu:.0f} s CPU)", flush=True)
            total = sum(r["wall_s"] for r in record["scripts"].values())
            cpu = sum(r["cpu_s"] for r in record["scripts"].values())
            record |= {"total_wall_s": round(total, 1), "total_cpu_s": round(cpu, 1)}
            atomic_write_json(out / "reproduce.json", record | {"load_average": os.getloadavg()})
    failed = [n for n, r in record["scripts"].items() if r["status"] != "ok"]
    total = sum(r["wall_s"] for r in record["scripts"].values())
    cpu = sum(r["cpu_s"] for r in record["scripts"].values())
    print(
        f"reproduce: {len(record['scripts']) - len(failed)}/{len(record['scripts'])} experiments "
        f"ok in {total:.0f} s ({cpu:.0f} s CPU); results in {out}"
        + (f"; FAILED: {failed}" if failed else ""),
        file=sys.stderr,
    )
    return 1 if failed else 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="every script's --quick")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--only", nargs="+", default=None, choices=NAMES)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--executor", default="local", choices=["local", "dask", "ray"])
    parser.add_argument("--address", default=None)
    # The options are reproduce's parameters, by name.
    return reproduce(**vars(parser.parse_args(argv)))


if __name__ == "__main__":
    sys.exit(main())
