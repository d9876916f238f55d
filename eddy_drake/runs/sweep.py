"""Resumable sweeps: run trials (``eddy_drake.runs.sweep_spec.Trial``) on a local pool, Dask or Ray.

Each finished trial is written atomically as ``OUT/trials/<key>.json`` (its trial, the resolved
scenario, the result, timing and peak memory), where ``key`` hashes the resolved scenario, seed and
trial function, so a rerun skips what is done and a killed sweep resumes where it stopped (and a
sweep given other sweeps' folders, ``reuse_from``, copies their records of the same keys instead of
running those trials: the analysis scripts of one output folder share their common trials).  A trial
that raised is written to ``OUT/failed/<key>.json`` (with its traceback) and retried by the next run.
Every record carries its key and the SHA-256 of its content (``digest``, over its canonical JSON
without that field), checked whenever it is read (``read_record``): a truncated, garbage, other
layout or edited record, or another trial's record under this key's name, is a bad record, reported
on stderr and recomputed on resume, and listed as such (never a crash) by ``load_records``.
The results travel back to the process that runs the sweep, which alone writes files: workers on
other machines need no shared file system.

Executors: ``local`` (default), a process pool whose workers exit when the sweep's process dies
(each watches its parent), so killing a sweep leaves no orphans; ``dask`` (``distributed``: a
``LocalCluster`` on 127.0.0.1, or ``--address`` of a running scheduler); ``ray`` (a local Ray on
127.0.0.1 only, with its own temporary folder, or ``--address`` of a cluster).  Dask and Ray are optional
extras (``pip install eddy_drake[dask]`` / ``[ray]``).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import json
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Iterable, Iterator
from pathlib import Path

from eddy_drake.common.atomic_io import atomic_write_json
from eddy_drake.runs.sweep_spec import Trial
from eddy_drake.scenario.schema import ScenarioError

EXECUTORS = ("local", "dask", "ray")
#: A trial file's layout version (bump when its fields change meaning); 2: the key and digest are
#: checked on every read.
FORMAT = 2
#: The fields every record has (``read_record`` checks them).
RECORD_FIELDS = ("format", "key", "trial", "result", "error", "timing", "digest")
#: What ``load_records`` reports for a bad record, before the reason.
BAD_RECORD = "bad record"


class SweepError(ScenarioError):
    """A sweep that cannot run (bad executor, an unreachable cluster); the message says which."""


class SweepInterrupted(KeyboardInterrupt):
    """SIGTERM (or Ctrl-C) during a sweep: the finished trials are on disk; a rerun resumes."""


def _raise_interrupted(signum, frame):
    raise SweepInterrupted(f"signal {signum}")


class TrialsFailed(RuntimeError):
    """Raised by ``results`` when some trials failed; the finished ones are on disk."""


# --- what runs in a worker -------------------------------------------------------------------


def _peak_rss_reset() -> bool:
    """Resets the kernel's peak-RSS counter of this process (Linux >= 4.0), so VmHWM is per trial."""
    try:
        with open("/proc/self/clear_refs", "w") as handle:
            handle.write("5")
        return True
    except OSError:
        return False


def _peak_rss_mb() -> float | None:
    try:
        with open("/proc/self/status") as handle:
            for line in handle:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    try:
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    except ImportError:
        return None


_CODE: dict | None = None


def code_revision() -> dict:
    """The source tree that runs the trials: its git commit and whether it had uncommitted changes
    (``dirty``), found once per process from this package's folder; None for either when that
    folder is no git checkout (an installed wheel, a worker on another machine without git)."""
    global _CODE
    if _CODE is None:
        import subprocess

        folder = Path(__file__).resolve().parent.parent
        _CODE = {"commit": None, "dirty": None, "source": str(folder)}
        try:
            run = dict(cwd=folder, capture_output=True, text=True, timeout=20, check=True)
            _CODE["commit"] = subprocess.run(["git", "rev-parse", "HEAD"], **run).stdout.strip()
            status = subprocess.run(
                ["git", "status", "--porcelain", "--untracked-files=no"], **run
            ).stdout
            _CODE["dirty"] = bool(status.strip())
        except (OSError, subprocess.SubprocessError):
            pass
    return dict(_CODE)


def _function(path: str):
    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name)


def execute(payload: dict) -> dict:
    """Runs one trial (in whichever process the executor chose) and returns its record."""
    trial = Trial.from_dict(payload["trial"])
    per_trial = _peak_rss_reset()
    started = time.time()
    start = time.perf_counter()
    record = {"key": payload["key"], "result": None, "error": None}
    try:
        scenario, record["scenario_yaml"] = trial.resolve()
        result = _function(trial.function)(scenario, **trial.kwargs)
        result = json.loads(json.dumps(result, default=_jsonable))
        # Timings vary from run to run: kept beside the result, so results compare exactly.
        extra_timing = result.pop("timing", {}) if isinstance(result, dict) else {}
        record["result"] = result
    except Exception:  # a failed trial is recorded and retried by the next run, not fatal
        record["error"] = traceback.format_exc(limit=20)
    import socket

    record["timing"] = {
        "wall_s": time.perf_counter() - start,
        "started": started,
        "peak_rss_mb": _peak_rss_mb(),
        "peak_rss_is_per_trial": per_trial,
        "pid": os.getpid(),
        "host": socket.gethostname(),
    }
    if record["error"] is None:
        record["timing"]["reported"] = extra_timing
    record["code"] = code_revision()
    return record


def _lost(payload: dict, error: BaseException) -> dict:
    """The record of a trial whose worker died or whose result could not be fetched (an engine's
    error, e.g. a worker killed for memory): failed, so the next run retries it."""
    message = "".join(traceback.format_exception_only(type(error), error)).strip()
    return {
        "key": payload["key"],
        "result": None,
        "error": f"the engine lost this trial: {message}",
        "timing": {"wall_s": None, "peak_rss_mb": None, "pid": None, "host": None},
    }


def _jsonable(value):
    import numpy as np

    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")


def summary_trial(scenario, log_step: int = 10) -> dict:
    """The default trial: ``eddy_drake.runs.summary.summarize`` and a compact log (every ``log_step``-th
    logged sample of the true and desired states, rounded to 10 um / 1e-4)."""
    import numpy as np

    from eddy_drake.diagrams.simulation import run_simulation
    from eddy_drake.runs.summary import collect_logs, summarize

    run = run_simulation(scenario)
    logs = collect_logs(run)
    summary = summarize(scenario, run, logs)
    step = slice(None, None, max(1, int(log_step)))
    summary["log"] = {
        "time_s": np.round(logs["time"][step], 6).tolist(),
        "true_state": np.round(logs["true_state"][step, :7], 5).tolist(),
        "desired_state": np.round(logs["desired_state"][step, :7], 5).tolist(),
    }
    summary["timing"] = {
        name: summary.pop(name, None)
        for name in ("wall_time_s", "real_time_factor", "solve_ms_median")
    }
    return summary


# --- executors -------------------------------------------------------------------------------


def _watch_parent(parent_pid: int) -> None:
    """Worker initialiser: exit at once when the sweep's process is gone (killed, even -9)."""

    def watch():
        while True:
            if os.getppid() != parent_pid:
                os._exit(1)
            time.sleep(0.2)

    threading.Thread(target=watch, daemon=True, name="watch-parent").start()


#: The local pool replaces its workers after this many trials each: pydrake keeps a closed-loop
#: diagram with Python systems alive after its run (its reference cycles pass through C++), ~2 MB
#: per trial, so a worker that ran 2000 trials of a long sweep would hold GBs (analysis/notes/sweeps.md).
TRIALS_PER_WORKER = 25


#: Set inside ``shared_local_pool``: {(workers, trials_per_worker): {"pool", "taken"}}.
_SHARED_POOLS: dict | None = None


@contextlib.contextmanager
def shared_local_pool():
    """Inside it, the local sweeps share their process pool (one per worker count), still renewed
    after ``trials_per_worker`` trials per worker, instead of each sweep starting and stopping its
    own: a run of many small sweeps (``eddy-drake reproduce``) pays the workers' start (imports,
    the first trial's warm-up) once per block instead of once per sweep.  Its pools are shut down
    (their workers joined) when it ends."""
    global _SHARED_POOLS
    outer, _SHARED_POOLS = _SHARED_POOLS, {}
    try:
        yield
    finally:
        pools, _SHARED_POOLS = _SHARED_POOLS, outer
        for entry in pools.values():
            entry["pool"].shutdown(wait=True)


def shared_pool_pids() -> list[int]:
    """The live worker processes of ``shared_local_pool``'s pools (not joined yet, so not in
    ``getrusage(RUSAGE_CHILDREN)``)."""
    return [
        pid
        for entry in (_SHARED_POOLS or {}).values()
        for pid in list(getattr(entry["pool"], "_processes", None) or {})
    ]


class LocalExecutor:
    """A process pool of ``workers`` spawned processes that die with their parent (1: in-process),
    replaced by a fresh pool after each block of ``workers * trials_per_worker`` trials (one worker
    may take more than its share of a block, since the pool spawns processes on demand;
    ``ProcessPoolExecutor``'s own ``max_tasks_per_child`` deadlocks on Python 3.11, cpython
    gh-115634); inside ``shared_local_pool`` the pool outlives the sweep and serves the next one."""

    def __init__(self, workers: int, trials_per_worker: int = TRIALS_PER_WORKER):
        self.workers = max(1, int(workers))
        self.trials_per_worker = max(1, int(trials_per_worker))
        self.pool = None

    def _new_pool(self):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        # spawn, not fork: a fresh interpreter per worker (no inherited threads or locks).
        return ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_watch_parent,
            initargs=(os.getpid(),),
        )

    def _shared(self) -> dict | None:
        if _SHARED_POOLS is None:
            return None
        return _SHARED_POOLS.get((self.workers, self.trials_per_worker))

    def _acquire(self) -> int:
        """Sets ``self.pool``; returns how many more trials it may take."""
        capacity = self.workers * self.trials_per_worker
        if _SHARED_POOLS is None:
            self.pool = self._new_pool()
            return capacity
        entry = self._shared()
        if entry is not None and entry["taken"] >= capacity:  # used up: renew
            del _SHARED_POOLS[(self.workers, self.trials_per_worker)]
            entry["pool"].shutdown(wait=True)
            entry = None
        if entry is None:
            entry = {"pool": self._new_pool(), "taken": 0}
            _SHARED_POOLS[(self.workers, self.trials_per_worker)] = entry
        self.pool = entry["pool"]
        return capacity - entry["taken"]

    def _release(self, taken: int, broken: bool) -> None:
        pool, self.pool = self.pool, None
        entry = self._shared()
        if entry is not None and entry["pool"] is pool:
            if not broken:
                entry["taken"] += taken
                return
            del _SHARED_POOLS[(self.workers, self.trials_per_worker)]  # a worker died
        pool.shutdown(wait=True)

    def run(self, payloads: list[dict]) -> Iterator[dict]:
        if self.workers == 1:
            for payload in payloads:
                yield execute(payload)
            return
        from concurrent.futures import as_completed
        from concurrent.futures.process import BrokenProcessPool

        position = 0
        while position < len(payloads):
            room = self._acquire()
            block = payloads[position : position + room]
            position += len(block)
            futures = {self.pool.submit(execute, p): p for p in block}
            broken = False
            try:
                for future in as_completed(futures):
                    try:
                        yield future.result()
                    except (BrokenProcessPool, OSError) as error:  # a worker died (OOM, kill)
                        broken = True
                        yield _lost(futures[future], error)
            finally:
                for future in futures:
                    future.cancel()
            self._release(len(block), broken)

    def close(self, abort: bool = False) -> None:
        if self.pool is None:
            return
        entry = self._shared()
        if entry is not None and entry["pool"] is self.pool:  # stopped mid-sweep: not reusable
            del _SHARED_POOLS[(self.workers, self.trials_per_worker)]
        if abort:  # interrupted: the trials in flight are lost anyway, so do not wait for them
            for process in list(getattr(self.pool, "_processes", {}).values()):
                process.terminate()
        self.pool.shutdown(wait=not abort, cancel_futures=True)
        self.pool = None


#: Seconds a Dask scheduler or Ray cluster given by ``--address`` has to accept the connection.
#: A cluster that is up answers at once; a wrong address otherwise waits in the engine's own
#: retries (Ray's for minutes, Dask's for ever behind a port that accepts but never answers).
CONNECT_TIMEOUT_S = 10.0


def _one_line(error: BaseException) -> str:
    text = " ".join(str(error).split()) or type(error).__name__
    return text if len(text) <= 200 else text[:200] + "..."


#: The HTTP/2 client preface and an empty SETTINGS frame (RFC 9113, section 3.4).  A Ray
#: cluster's address is its GCS, a gRPC server, which answers them with a SETTINGS frame at once.
_HTTP2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])
_HTTP2_FRAME_HEADER_BYTES = 9
_HTTP2_SETTINGS = 0x04


def _check_reachable(engine: str, address: str, timeout_s: float, *, http2: bool = False) -> None:
    """A TCP connection to ``address``'s host:port (any ``scheme://``) within ``timeout_s``, else
    SweepError: a refused or unroutable address fails here, in one line, before the engine tries.
    With ``http2`` the peer must also answer the HTTP/2 preface with a SETTINGS frame within the
    same time (Ray: its own client would retry a silent or foreign port for minutes, logging from
    its threads).  Addresses without a port (Ray's ``auto``) are left to the engine."""
    import socket

    host, separator, port = address.split("://", 1)[-1].rpartition(":")
    if not separator or not port.isdigit():
        return
    deadline = time.monotonic() + timeout_s
    try:
        connection = socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s)
    except OSError as error:
        reason = error.strerror or _one_line(error)
        raise SweepError(
            f"--address: cannot reach the {engine} at {address!r} ({reason})"
        ) from None
    with connection:
        if not http2:
            return
        reply = b""
        try:
            connection.sendall(_HTTP2_PREFACE)
            while len(reply) < _HTTP2_FRAME_HEADER_BYTES:
                connection.settimeout(max(deadline - time.monotonic(), 1e-3))
                chunk = connection.recv(_HTTP2_FRAME_HEADER_BYTES - len(reply))
                if not chunk:
                    break
                reply += chunk
        except TimeoutError:
            raise SweepError(
                f"--address: no answer from the {engine} at {address!r} within {timeout_s:g} s"
            ) from None
        except OSError as error:
            reason = error.strerror or _one_line(error)
            raise SweepError(
                f"--address: cannot reach the {engine} at {address!r} ({reason})"
            ) from None
        if len(reply) < _HTTP2_FRAME_HEADER_BYTES or reply[3] != _HTTP2_SETTINGS:
            raise SweepError(
                f"--address: {address!r} does not answer as a {engine} (no gRPC/HTTP/2 reply)"
            )


def _is_loopback(address: str | None) -> bool:
    """Whether ``address`` (host:port, any ``scheme://``; None: a local instance) is on this host's
    loopback interface."""
    import ipaddress

    if address is None:
        return True
    host = address.split("://", 1)[-1].rpartition(":")[0].strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _connect(
    engine: str, address: str, connect, timeout_s: float = CONNECT_TIMEOUT_S, *, http2=False
):
    """``connect()`` (the engine's connection to ``address``) within ``timeout_s``, else SweepError.

    The engines' own timeouts do not cover every case (Ray retries for minutes; a Dask client
    waits for ever on a port that accepts but never answers), so the attempt runs in a daemon
    thread that is abandoned at the deadline: the sweep fails with one line (exit 2) and the
    process can exit.
    """
    _check_reachable(engine, address, timeout_s, http2=http2)
    outcome = {}

    def attempt():
        try:
            outcome["client"] = connect()
        except BaseException as error:  # reported to the caller below
            outcome["error"] = error

    thread = threading.Thread(target=attempt, name=f"connect to {address}", daemon=True)
    thread.start()
    thread.join(timeout_s)
    if thread.is_alive():
        raise SweepError(
            f"--address: no answer from the {engine} at {address!r} within {timeout_s:g} s"
        )
    if "error" in outcome:
        raise SweepError(
            f"--address: cannot connect to the {engine} at {address!r} "
            f"({_one_line(outcome['error'])})"
        )
    return outcome["client"]


class DaskExecutor:
    """``distributed``: a LocalCluster of single-threaded worker processes on 127.0.0.1, or the
    scheduler at ``address``."""

    def __init__(
        self, workers: int, address: str | None = None, timeout_s: float = CONNECT_TIMEOUT_S
    ):
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise SweepError(
                "--executor dask: needs the 'distributed' package (pip install eddy_drake[dask])"
            ) from None
        self.cluster = None
        if address:
            self.client = _connect(
                "Dask scheduler", address, lambda: Client(address, timeout=timeout_s), timeout_s
            )
        else:
            self.cluster = LocalCluster(
                n_workers=max(1, int(workers)),
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
                worker_dashboard_address=None,
            )
            self.client = Client(self.cluster)

    def run(self, payloads: list[dict]) -> Iterator[dict]:
        from distributed import as_completed

        futures = self.client.map(execute, payloads, pure=False, retries=0)
        by_key = {future.key: payload for future, payload in zip(futures, payloads, strict=True)}
        try:
            for future in as_completed(futures):
                try:
                    yield future.result()
                except Exception as error:  # a worker died (KilledWorker) or the result was lost
                    yield _lost(by_key[future.key], error)
        finally:
            self.client.cancel(futures)

    def close(self, abort: bool = False) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


class RayExecutor:
    """Ray: a local instance (``workers`` CPUs, on 127.0.0.1 only, no dashboard, its own temporary
    folder) or the cluster at ``address``.

    Ray replaces a loopback address, the one given for its local instance and a user's
    ``--address 127.0.0.1:port`` alike, by the host's outward IP, and its servers then listen on
    every interface (a known Ray behaviour); its switch for hosts without multi-machine clusters
    (``ray_constants.ENABLE_RAY_CLUSTER``) keeps every address on the loopback interface, and is
    set for as long as the executor runs on a loopback address.  Ray's Python log lines below
    ERROR stay off the sweep's stderr.
    """

    def __init__(
        self, workers: int, address: str | None = None, timeout_s: float = CONNECT_TIMEOUT_S
    ):
        try:
            import ray
        except ImportError:
            raise SweepError(
                "--executor ray: needs the 'ray' package (pip install eddy_drake[ray])"
            ) from None
        self.ray = ray
        self.started = not ray.is_initialized()
        self.temp_dir = None
        self._cluster_switch = None
        # Internal to Ray: absent in another version, the local instance is as Ray makes it (the
        # tests check that it listens on loopback only).
        ray_constants = getattr(getattr(ray, "_private", None), "ray_constants", None)
        if self.started:
            if _is_loopback(address) and hasattr(ray_constants, "ENABLE_RAY_CLUSTER"):
                self._cluster_switch = (ray_constants, ray_constants.ENABLE_RAY_CLUSTER)
                ray_constants.ENABLE_RAY_CLUSTER = False
            try:
                self._start(workers, address, timeout_s)
            except BaseException:
                self._restore_cluster_switch()
                raise
        # max_calls: Ray replaces a worker process after that many trials (see TRIALS_PER_WORKER).
        self.remote = ray.remote(num_cpus=1, max_retries=0, max_calls=TRIALS_PER_WORKER)(execute)

    def _start(self, workers: int, address: str | None, timeout_s: float) -> None:
        import logging

        ray = self.ray
        if address:
            _connect(
                "Ray cluster",
                address,
                lambda: ray.init(address=address, log_to_driver=False, logging_level=logging.ERROR),
                timeout_s,
                http2=True,
            )
            return
        import tempfile

        # Short: Ray's socket paths under it must fit in 107 characters.
        self.temp_dir = tempfile.mkdtemp(prefix="ray", dir="/tmp")
        ray.init(
            num_cpus=max(1, int(workers)),
            include_dashboard=False,
            _node_ip_address="127.0.0.1",
            _temp_dir=self.temp_dir,
            log_to_driver=False,
            logging_level=logging.ERROR,
            runtime_env={"env_vars": {"PYTHONPATH": os.environ.get("PYTHONPATH", "")}},
        )

    def _restore_cluster_switch(self) -> None:
        if self._cluster_switch is not None:
            constants, value = self._cluster_switch
            constants.ENABLE_RAY_CLUSTER = value
            self._cluster_switch = None

    def run(self, payloads: list[dict]) -> Iterator[dict]:
        refs = {self.remote.remote(p): p for p in payloads}
        pending = list(refs)
        try:
            while pending:
                done, pending = self.ray.wait(pending, num_returns=1)
                try:
                    yield self.ray.get(done[0])
                except self.ray.exceptions.RayError as error:  # e.g. a worker killed for memory
                    yield _lost(refs[done[0]], error)
        finally:
            for ref in pending:
                self.ray.cancel(ref, force=True)

    def close(self, abort: bool = False) -> None:
        if self.started:
            self.ray.shutdown()
            self._restore_cluster_switch()
            if self.temp_dir is not None:
                import shutil

                shutil.rmtree(self.temp_dir, ignore_errors=True)


def make_executor(
    executor: str, workers: int, address: str | None = None, timeout_s: float = CONNECT_TIMEOUT_S
):
    """The executor; with ``address``, connected within ``timeout_s`` (else SweepError)."""
    if executor == "local":
        if address:
            raise SweepError("--address: only for --executor dask or ray")
        return LocalExecutor(workers)
    if executor == "dask":
        return DaskExecutor(workers, address, timeout_s)
    if executor == "ray":
        return RayExecutor(workers, address, timeout_s)
    raise SweepError(f"--executor: must be one of {list(EXECUTORS)} (got {executor!r})")


# --- the sweep -------------------------------------------------------------------------------


def trial_path(out: Path, key: str) -> Path:
    return out / "trials" / f"{key}.json"


def record_digest(record: dict) -> str:
    """SHA-256 (hex) of a record's canonical JSON (sorted keys, no spaces) without ``digest``.

    The JSON of the values as stored: a float is written and read back exactly (shortest repr), so
    the digest of a loaded record is the one written, on any machine."""
    body = {name: value for name, value in record.items() if name != "digest"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def seal_record(record: dict) -> dict:
    """``record`` as JSON values (tuples as lists) with its ``digest``."""
    body = json.loads(json.dumps({k: v for k, v in record.items() if k != "digest"}))
    return body | {"digest": record_digest(body)}


def write_record(path: Path, record: dict) -> None:
    """Writes ``record`` sealed (``seal_record``) to ``path`` atomically."""
    atomic_write_json(path, seal_record(record))


def _record_problem(data, key: str) -> str | None:
    if not isinstance(data, dict):
        return f"not a trial record (a JSON {type(data).__name__})"
    missing = [name for name in RECORD_FIELDS if name not in data]
    if data.get("format") != FORMAT:
        return f"layout format {data.get('format')!r}, expected {FORMAT}"
    if missing:
        return f"no {missing[0]!r} field"
    if not isinstance(data["key"], str) or data["key"] != key:
        return f"it is the record of trial {str(data['key'])[:40]!r}, not of {key!r}"
    if not isinstance(data["trial"], dict) or not isinstance(data["timing"], dict):
        return "its 'trial' or 'timing' is not a mapping"
    if data["error"] is not None and not isinstance(data["error"], str):
        return "its 'error' is neither null nor text"
    if not isinstance(data["digest"], str) or data["digest"] != record_digest(data):
        return "its digest does not match its content (edited or corrupted)"
    return None


def read_record(path: Path, key: str) -> tuple[dict | None, str | None]:
    """The record of trial ``key`` at ``path``, checked: ``(record, None)``; ``(None, None)`` when
    there is no file; ``(None, reason)`` for a bad record (unreadable, not JSON, another layout,
    another trial's record, a digest that does not match).  Never raises for a file's content."""
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        return None, None
    except OSError as error:
        return None, f"unreadable ({error.strerror or type(error).__name__})"
    return parse_record(data, key)


def parse_record(data: bytes, key: str) -> tuple[dict | None, str | None]:
    """``read_record`` of a file's bytes: ``(record, None)`` or ``(None, reason)``."""
    try:
        record = json.loads(data.decode("utf-8"))
    except (ValueError, RecursionError):  # UnicodeDecodeError is a ValueError
        return None, "not JSON (truncated or garbage)"
    try:
        problem = _record_problem(record, key)
    except (TypeError, ValueError, RecursionError):  # e.g. a value JSON cannot write back
        problem = "not a trial record"
    return (None, problem) if problem else (record, None)


def _good_record(out: Path, key: str, description: str) -> dict | None:
    """The good finished record of ``key`` under ``out``, or None; a bad one is reported."""
    path = trial_path(out, key)
    record, problem = read_record(path, key)
    if problem is not None:
        print(f"{description}: {path}: {BAD_RECORD}, {problem}; recomputing it", file=sys.stderr)
    if record is not None and record["error"] is not None:
        return None
    return record


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("eddy_drake")
    except Exception:  # not installed (run from a source tree)
        return "unknown"


def _fingerprint(trials: list[Trial]) -> str:
    """What a trial's resolved scenario depends on besides its own fields: the schema's defaults
    and the base scenario files.  Equal fingerprints let a rerun reuse the plan's keys."""
    import hashlib

    from pydrake.common.yaml import yaml_dump_typed

    from eddy_drake.scenario.loading import scenario_path
    from eddy_drake.scenario.schema import Scenario

    digest = hashlib.sha256(yaml_dump_typed(Scenario()).encode())
    for name in sorted({t.scenario for t in trials}):
        try:
            digest.update(scenario_path(name).read_bytes())
        except (ScenarioError, OSError):
            digest.update(f"missing {name}".encode())
    return digest.hexdigest()[:20]


def prepare(trials: list[Trial], out: str | Path, spec: dict | None = None) -> list[dict]:
    """Resolves every trial (ScenarioError on a bad one, before anything runs), writes the plan
    ``OUT/sweep.json``, and returns one entry per trial: {"key", "trial"}.

    A rerun whose plan has the same fingerprint (schema defaults, base files) reuses the plan's key
    of every trial it lists unchanged, so resuming a long sweep does not resolve it all again.
    """
    out = Path(out)
    fingerprint = _fingerprint(trials)
    known = {}
    plan_path = out / "sweep.json"
    if plan_path.exists():
        # Not a plan (a user's file of this name, or damaged): refused, never overwritten.
        old = _read_plan(out)
        if old.get("fingerprint") == fingerprint:
            for entry in old.get("trials", []):
                entry = dict(entry)
                key = entry.pop("key")
                known[json.dumps(entry, sort_keys=True, default=_jsonable)] = key
    entries = []
    for index, trial in enumerate(trials):
        data = trial.as_dict()
        key = known.get(json.dumps(data, sort_keys=True, default=_jsonable))
        if key is None:
            try:
                key = trial.key(trial.resolve()[1])
            except ScenarioError as error:
                raise ScenarioError(f"trial {index} ({_describe(trial)}): {error}") from None
        entries.append({"key": key, "trial": data})
    (out / "trials").mkdir(parents=True, exist_ok=True)
    plan = {
        "format": FORMAT,
        "fingerprint": fingerprint,
        "spec": spec,
        "trials": [{"key": e["key"], **e["trial"]} for e in entries],
    }
    atomic_write_json(plan_path, plan)
    return entries


def _describe(trial: Trial) -> str:
    labels = {k: v for k, v in trial.labels.items()}
    return ", ".join(f"{k}={v}" for k, v in labels.items()) or f"seed={trial.seed}"


def run_sweep(
    trials: list[Trial],
    out: str | Path,
    *,
    executor: str = "local",
    workers: int = 2,
    address: str | None = None,
    spec: dict | None = None,
    progress: bool = True,
    description: str = "sweep",
    reuse_from: Iterable[str | Path] = (),
) -> dict:
    """Runs the trials not yet on disk under ``out``; returns {"done", "ran", "failed", "reused",
    "wall_s", ...}.  A trial whose key has a finished record in one of the sweep folders
    ``reuse_from`` is copied from there (``_reuse``), not run.

    Interrupting (Ctrl-C, a kill) loses only the trials in flight; a rerun resumes.
    """
    out = Path(out)
    entries = prepare(trials, out, spec)
    unique = {e["key"]: e for e in entries}
    todo = [e for key, e in unique.items() if _good_record(out, key, description) is None]
    done_before = len(unique) - len(todo)
    reused = _reuse(out, todo, reuse_from)
    todo = [e for e in todo if e["key"] not in reused]
    stats = {
        "trials": len(unique),
        "done_before": done_before,
        "reused": len(reused),
        "ran": 0,
        "failed": 0,
    }
    start = time.perf_counter()
    # Connected first: an address that does not answer is one line, before any progress output.
    runner = make_executor(executor, workers if len(todo) > 1 else 1, address) if todo else None
    if progress:
        print(
            f"{description}: {len(unique)} trials, {done_before} already done"
            + (f", {len(reused)} copied from other sweeps" if reused else "")
            + f"; {len(todo)} to run on {executor} ({workers} workers)",
            file=sys.stderr,
        )
    if todo:
        bar = _bar(len(unique), done_before, description, progress)
        # SIGTERM stops the sweep cleanly (finished trials stay, workers are stopped), as Ctrl-C does.
        previous = None
        if threading.current_thread() is threading.main_thread():
            previous = signal.signal(signal.SIGTERM, _raise_interrupted)
        aborted = True
        try:
            payloads = [{"key": e["key"], "trial": e["trial"]} for e in todo]
            for record in runner.run(payloads):
                _store(out, unique[record["key"]], record)
                stats["ran"] += 1
                stats["failed"] += record["error"] is not None
                bar.update(1)
                bar.set_postfix(failed=stats["failed"], refresh=False)
            aborted = False
        finally:
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)
            runner.close(abort=aborted)
            bar.close()
    stats["wall_s"] = time.perf_counter() - start
    stats["done"] = sum(read_record(trial_path(out, key), key)[0] is not None for key in unique)
    stats["keys"] = [e["key"] for e in entries]
    return stats


def _reuse(out: Path, todo: list[dict], folders: Iterable[str | Path]) -> set[str]:
    """Copies into ``out`` the finished records of ``todo``'s keys found in the sweep folders
    ``folders`` (with this sweep's own trial entry, i.e. its labels, and ``reused_from``); returns
    their keys.  The key hashes everything a result depends on (resolved scenario, seed, function,
    kwargs), so the record is the one this sweep would compute."""
    wanted = {e["key"]: e for e in todo}
    reused: set[str] = set()
    for folder in folders:
        folder = Path(folder)
        if not wanted.keys() - reused:
            break
        if not (folder / "trials").is_dir() or folder.resolve() == out.resolve():
            continue
        for key in sorted(wanted.keys() - reused):
            stored, _ = read_record(trial_path(folder, key), key)
            if stored is None or stored["error"] is not None:  # none, bad or failed: run it here
                continue
            stored["trial"] = wanted[key]["trial"]
            stored["reused_from"] = str(folder)
            write_record(trial_path(out, key), stored)
            reused.add(key)
    return reused


def _store(out: Path, entry: dict, record: dict) -> None:
    payload = {
        "format": FORMAT,
        "key": entry["key"],
        "trial": entry["trial"],
        "scenario_yaml": record.get("scenario_yaml"),
        "result": record["result"],
        "error": record["error"],
        "timing": record["timing"],
        "version": _version(),
        "code": record.get("code"),
    }
    failed = out / "failed" / f"{entry['key']}.json"
    if record["error"] is None:
        write_record(trial_path(out, entry["key"]), payload)
        failed.unlink(missing_ok=True)
    else:
        failed.parent.mkdir(exist_ok=True)
        write_record(failed, payload)
        print(
            f"trial {_describe(Trial.from_dict(entry['trial']))} failed: "
            f"{record['error'].strip().splitlines()[-1]}",
            file=sys.stderr,
        )


def _bar(total, initial, description, enabled):
    from tqdm import tqdm

    return tqdm(
        total=total,
        initial=initial,
        desc=description,
        unit="trial",
        disable=not enabled,
        smoothing=0.1,
        dynamic_ncols=True,
        file=sys.stderr,
    )


def _read_plan(out: Path) -> dict:
    """``OUT/sweep.json`` checked (SweepError naming it when it is not a sweep's plan)."""
    plan_path = out / "sweep.json"
    if not plan_path.exists():
        raise SweepError(f"{out}: no sweep.json here (not a sweep's output folder)")
    try:
        plan = json.loads(plan_path.read_bytes().decode("utf-8"))
        trials = plan["trials"]
        if not isinstance(trials, list) or not all(
            isinstance(entry, dict) and isinstance(entry.get("key"), str) for entry in trials
        ):
            raise ValueError("trials")
    except (OSError, ValueError, KeyError, TypeError, RecursionError):
        raise SweepError(
            f"{plan_path}: not a sweep plan (unreadable, truncated or edited)"
        ) from None
    return plan


def load_records(out: str | Path) -> list[dict]:
    """Every trial of the plan ``OUT/sweep.json`` in order, from the result files on disk:
    {"key", "labels", "trial", "result", "error", "timing", "code"} (``code``: the commit that
    computed it, ``code_revision``); a trial not run yet has result None and error "not run", a
    trial whose file is bad (``read_record``) result None and error "bad record: <reason>"."""
    out = Path(out)
    plan = _read_plan(out)
    records = []
    for entry in plan["trials"]:
        key = entry["key"]
        labels = entry.get("labels")
        record = {"key": key, "labels": labels if isinstance(labels, dict) else {}, "trial": entry}
        problems = []
        for path in (trial_path(out, key), out / "failed" / f"{key}.json"):
            stored, problem = read_record(path, key)
            if stored is not None:
                record.update(
                    result=stored["result"],
                    error=stored["error"],
                    timing=stored["timing"],
                    code=stored.get("code"),
                )
                break
            if problem is not None:
                problems.append(f"{BAD_RECORD}: {path.name} {problem}")
        else:
            error = problems[0] if problems else "not run"
            record.update(result=None, error=error, timing=None, code=None)
        records.append(record)
    return records


def results(
    trials: list[Trial],
    out: str | Path,
    *,
    executor: str = "local",
    workers: int = 2,
    address: str | None = None,
    description: str = "trials",
    progress: bool = True,
    spec: dict | None = None,
    reuse_from: Iterable[str | Path] = (),
) -> list[dict]:
    """Runs (or resumes) the trials and returns each one's ``labels | result`` in order, with the
    timings the trial function reported (its result's ``"timing"`` mapping) merged back in.

    The analysis scripts' entry point.  Raises TrialsFailed if any trial failed (after running all
    the others, so a rerun redoes only those).
    """
    stats = run_sweep(
        trials,
        out,
        executor=executor,
        workers=workers,
        address=address,
        progress=progress,
        description=description,
        spec=spec,
        reuse_from=reuse_from,
    )
    entries = {}
    for key in stats["keys"]:
        if key not in entries:
            stored, _ = read_record(trial_path(Path(out), key), key)
            if stored is not None and stored["error"] is None:
                entries[key] = stored
    missing = [t for t, key in zip(trials, stats["keys"], strict=True) if key not in entries]
    if missing:
        raise TrialsFailed(
            f"{len(missing)} of {len(trials)} trials failed (tracebacks in {Path(out) / 'failed'}); "
            f"the other results are kept and a rerun retries only these "
            f"(first: {_describe(missing[0])})"
        )
    print(
        f"{description}: {stats['ran']} trials run, {stats['done_before']} reused from {out}"
        + (f", {stats['reused']} copied from other sweeps" if stats["reused"] else "")
        + f" ({stats['wall_s']:.0f} s wall)",
        file=sys.stderr,
    )
    return [
        trial.labels | entries[key]["result"] | entries[key]["timing"].get("reported", {})
        for trial, key in zip(trials, stats["keys"], strict=True)
    ]
