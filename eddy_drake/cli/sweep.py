"""The ``sweep`` and ``reproduce`` commands of ``eddy-drake``, and a sweep's report.

eddy-drake sweep SPEC.yaml --out DIR [--executor local|dask|ray] [--address ADDR] [--workers N]
eddy-drake sweep DIR --report
eddy-drake reproduce [--quick] --out DIR [--executor ...] [--workers N]   (from a checkout)

The report (``report.md``, ``report.csv``, ``trials.csv``, ``report.png`` and, for trials with a
compact log, ``trajectories.png``) is rebuilt from the result files alone, so it can be made at any
time, also while the sweep runs elsewhere.  ``reproduce`` runs the experiments of the repository's
``analysis/`` folder (not installed) as ``python -m analysis.reproduce`` in the checkout.
"""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
from pathlib import Path

from eddy_drake.common.atomic_io import atomic_write_bytes, atomic_write_text
from eddy_drake.common.output_folder import OutputFolder, OutputPathError
from eddy_drake.runs.sweep import BAD_RECORD
from eddy_drake.runs.sweep_spec import aggregate, default_by, expand, flatten, load_spec

#: What the report shows of the default trial (summary_trial) unless the spec's report says.
DEFAULT_METRICS = (
    "mean_position_error_m",
    "max_position_error_m",
    "mean_orientation_error_rad",
    "saturation_fraction",
)


#: The report files a sweep writes into its folder (under the folder's manifest: a user's file of
#: one of these names is never replaced).
REPORT_FILES = ("report.csv", "trials.csv", "report.md", "report.png", "trajectories.png")


def add_parsers(sub) -> None:
    sweep = sub.add_parser(
        "sweep",
        help="run (or resume) a sweep spec; or --report on a sweep's folder",
        description="Runs the trials of SPEC not yet in --out; --report rebuilds the table and plots.",
    )
    sweep.add_argument("target", help="a sweep spec (YAML), or with --report a sweep's folder")
    sweep.add_argument("--out", default=None, help="the sweep's folder (results, report)")
    _add_executor_arguments(sweep)
    sweep.add_argument("--report", action="store_true", help="only rebuild the report of a folder")
    reproduce = sub.add_parser("reproduce", help="run every experiment of analysis/")
    reproduce.add_argument("--quick", action="store_true", help="small versions (minutes)")
    reproduce.add_argument("--out", required=True)
    reproduce.add_argument("--only", nargs="+", default=None, help="these experiments only")
    _add_executor_arguments(reproduce)


def _add_executor_arguments(parser) -> None:
    parser.add_argument("--executor", default="local", choices=["local", "dask", "ray"])
    parser.add_argument("--address", default=None, help="a Dask scheduler or Ray cluster")
    parser.add_argument("--workers", type=int, default=2, help="local workers (default 2)")


def run(args) -> int:
    """Runs the parsed ``sweep`` / ``reproduce`` command; ScenarioError propagates (exit 2)."""
    from eddy_drake.runs.sweep import SweepError

    if args.workers < 1:
        raise SweepError(f"--workers: must be >= 1 (got {args.workers})")
    if args.command == "reproduce":
        return reproduce(args)
    if args.report:
        folder = Path(args.target if args.out is None else args.out)
        print(report(folder))
        return 0
    if args.out is None:
        raise SweepError("--out: required to run a sweep (the folder of its results)")
    return run_spec(Path(args.target), Path(args.out), args.executor, args.workers, args.address)


def run_spec(spec_path: Path, out: Path, executor="local", workers=2, address=None) -> int:
    from eddy_drake.runs.sweep import SweepError, SweepInterrupted, run_sweep

    spec = load_spec(spec_path)
    trials = expand(spec)
    name = spec.get("name") or spec_path.stem
    try:  # a file, a folder that cannot be written, a user's report file: before any trial runs
        OutputFolder(out, REPORT_FILES)
    except OutputPathError as error:
        raise SweepError(str(error)) from None
    try:
        stats = run_sweep(
            trials,
            out,
            executor=executor,
            workers=workers,
            address=address,
            spec=spec,
            progress=True,
            description=name,
        )
    except SweepInterrupted:
        print(
            f"{name}: interrupted; the finished trials are in {out}, rerun to resume",
            file=sys.stderr,
        )
        return 130
    print(report(out))
    print(
        f"{stats['done']}/{stats['trials']} trials done ({stats['ran']} run now, "
        f"{stats['failed']} failed, {stats['wall_s']:.0f} s); report in {out}",
        file=sys.stderr,
    )
    return 0 if stats["done"] == stats["trials"] else 3


def _metrics(spec: dict | None, records: list[dict]) -> list[str]:
    wanted = ((spec or {}).get("report") or {}).get("metrics")
    if wanted:
        return list(wanted)
    present = set()
    for record in records:
        if record.get("result"):
            present |= {
                k
                for k, v in flatten(record["result"]).items()
                if isinstance(v, (int, float)) and not isinstance(v, bool)
            }
    chosen = [m for m in DEFAULT_METRICS if m in present]
    return chosen or sorted(present)[:4]


def report(out: Path) -> str:
    """Writes the report files of the sweep folder ``out`` from its result files; returns the table
    (Markdown)."""
    from eddy_drake.runs.sweep import SweepError, load_records

    out = Path(out)
    records = load_records(out)  # SweepError for a folder without a readable plan
    plan = json.loads((out / "sweep.json").read_text())
    spec = plan.get("spec")
    by = default_by(records, spec)
    metrics = _metrics(spec, records)
    rows = aggregate(records, by=by, metrics=metrics)
    columns = [*by, "trials", "failed"] + [f"{m}.{s}" for m in metrics for s in ("mean", "std")]
    try:
        folder = OutputFolder(out, REPORT_FILES)
    except OutputPathError as error:
        raise SweepError(str(error)) from None
    folder.clear()
    atomic_write_text(out / "report.csv", _csv(rows, columns))
    atomic_write_text(out / "trials.csv", _trials_csv(records))
    table = _markdown(rows, columns, records)
    atomic_write_text(out / "report.md", table + "\n")
    _plot_metrics(records, by, metrics, out / "report.png")
    _plot_trajectories(records, out / "trajectories.png")  # only for trials with a compact log
    folder.written(*(name for name in REPORT_FILES if (out / name).exists()))
    return table


def _csv(rows, columns) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def _trials_csv(records) -> str:
    flat = []
    for record in records:
        row = {f"label.{k}": v for k, v in record["labels"].items()}
        row["key"] = record["key"]
        row["status"] = _status(record["error"])
        for k, v in flatten(record.get("result") or {}).items():
            row[k] = v
        if record.get("timing"):
            row["wall_s"] = record["timing"]["wall_s"]
            row["peak_rss_mb"] = record["timing"]["peak_rss_mb"]
        flat.append(row)
    columns = list(dict.fromkeys(k for row in flat for k in row))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns)
    writer.writeheader()
    for row in flat:
        writer.writerow({k: json.dumps(v) if isinstance(v, list) else v for k, v in row.items()})
    return buffer.getvalue()


def _status(error: str | None) -> str:
    """A trial's status in the report: done, not run, bad record (recomputed by a rerun), failed."""
    if error is None or error == "not run":
        return "done" if error is None else error
    return BAD_RECORD if error.startswith(BAD_RECORD) else "failed"


def _format(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _markdown(rows, columns, records) -> str:
    statuses = [_status(r["error"]) for r in records]
    done, failed, bad = (statuses.count(s) for s in ("done", "failed", BAD_RECORD))
    head = (
        f"{done}/{len(records)} trials done, {failed} failed, {statuses.count('not run')} not run"
    )
    if bad:
        head += f", {bad} bad records (recomputed by a rerun)"
    walls = [r["timing"]["wall_s"] for r in records if (r.get("timing") or {}).get("wall_s")]
    peaks = [r["timing"]["peak_rss_mb"] for r in records if r.get("timing")]
    if walls:
        head += f"; wall per trial median {sorted(walls)[len(walls) // 2]:.1f} s"
    if any(p is not None for p in peaks):
        head += f", peak RSS max {max(p for p in peaks if p is not None):.0f} MB"
    lines = [head, "", "| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for row in rows:
        lines.append("| " + " | ".join(_format(row.get(c, "")) for c in columns) + " |")
    return "\n".join(lines)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _png(fig) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    return buffer.getvalue()


def _group_name(labels: dict, by: list[str]) -> str:
    return ", ".join(f"{k.rsplit('.', 1)[-1]}={labels.get(k)}" for k in by) or "all"


def _plot_metrics(records, by, metrics, path: Path) -> None:
    """One panel per metric: every finished trial as a point, per group, with the group's mean."""
    if not metrics:
        return
    plt = _pyplot()
    groups = {}
    for record in records:
        if record["error"] is None and record["result"] is not None:
            name = _group_name(record["labels"], by)
            groups.setdefault(name, []).append(flatten(record["result"]))
    if not groups:
        return
    fig, axes = plt.subplots(
        1, len(metrics), figsize=(max(4.5, 1.1 * len(groups) + 2.5) * len(metrics) ** 0.5 + 2, 4.4)
    )
    axes = [axes] if len(metrics) == 1 else list(axes)
    names = list(groups)
    for ax, metric in zip(axes, metrics, strict=True):
        for x, name in enumerate(names):
            values = [f[metric] for f in groups[name] if isinstance(f.get(metric), (int, float))]
            if not values:
                continue
            ax.scatter([x] * len(values), values, s=14, alpha=0.6, color="tab:blue")
            ax.hlines(sum(values) / len(values), x - 0.3, x + 0.3, color="k", lw=1.5)
        ax.set_xticks(range(len(names)), names, rotation=30, ha="right", fontsize=7)
        ax.set_title(metric, fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle(f"{sum(len(g) for g in groups.values())} trials (bar: group mean)", fontsize=10)
    fig.tight_layout()
    atomic_write_bytes(path, _png(fig))
    plt.close(fig)


def _plot_trajectories(records, path: Path) -> None:
    """Top view (x, y) of every trial with a compact log, and its desired path."""
    logged = [
        r
        for r in records
        if r["error"] is None and isinstance((r["result"] or {}).get("log"), dict)
    ]
    if not logged:
        return
    import numpy as np

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 5.5))
    first = np.asarray(logged[0]["result"]["log"]["desired_state"], float)
    if first.size:
        ax.plot(first[:, 0], first[:, 1], "k--", lw=1.2, label="desired (first trial)")
    for k, record in enumerate(logged):
        state = np.asarray(record["result"]["log"]["true_state"], float)
        if state.size:
            ax.plot(state[:, 0], state[:, 1], lw=0.8, alpha=0.7, label="trials" if k == 0 else None)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=8)
    ax.set_title(f"{len(logged)} trials, true positions (top view)", fontsize=10)
    fig.tight_layout()
    atomic_write_bytes(path, _png(fig))
    plt.close(fig)


def find_checkout(cwd: Path | None = None) -> Path | None:
    """The checkout whose ``analysis/`` experiments ``reproduce`` runs: the current directory, else
    the repository holding this package (an editable install); None when neither has them."""
    package_root = Path(__file__).resolve().parents[2]
    for folder in (Path.cwd() if cwd is None else Path(cwd), package_root):
        if (folder / "analysis" / "reproduce.py").is_file():
            return folder.resolve()
    return None


def reproduce(args) -> int:
    """Runs the checkout's experiment runner (``python -m analysis.reproduce``) in a subprocess: the
    experiments live in the repository, outside the install, and the package never imports them."""
    checkout = find_checkout()
    if checkout is None:
        print(
            "eddy-drake reproduce: no analysis/ here; run it from a checkout of the repository",
            file=sys.stderr,
        )
        return 2
    command = [sys.executable, "-m", "analysis.reproduce", "--out", str(Path(args.out).resolve())]
    command += ["--quick"] if args.quick else []
    command += ["--only", *args.only] if args.only else []
    command += ["--workers", str(args.workers), "--executor", args.executor]
    command += ["--address", args.address] if args.address else []
    return subprocess.run(command, cwd=checkout).returncode
