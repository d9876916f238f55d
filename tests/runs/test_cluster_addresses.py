"""Where the cluster engines listen and what a --address must answer.

The tests may bind and reach 127.0.0.1 only: every server a local Dask or Ray instance starts
must listen on the loopback interface, and a Ray address is probed (HTTP/2, as Ray's gRPC GCS
speaks it) before Ray's own client, which retries a silent port for minutes, is let near it.
"""

from __future__ import annotations

import ipaddress

import pytest

from eddy_drake.runs.sweep import SweepError, _check_reachable, make_executor

#: The server preface of an HTTP/2 peer: an empty SETTINGS frame (RFC 9113, section 3.5).
SETTINGS_FRAME = bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])


@pytest.mark.parametrize(
    ("reply", "message"),
    [
        (None, r"no answer from the Ray cluster at '127\.0\.0\.1:\d+' within 1 s"),
        (b"HTTP/1.1 400 Bad Request\r\n\r\n", r"does not answer as a Ray cluster"),
        (b"", r"does not answer as a Ray cluster"),  # accepts, then closes
    ],
)
def test_a_ray_address_that_is_not_a_gcs_fails_in_one_line_within_the_timeout(
    reply, message, loopback_server
):
    pytest.importorskip("ray")
    with pytest.raises(SweepError, match=message) as error:
        make_executor("ray", 1, loopback_server(reply), timeout_s=1.0)
    assert "\n" not in str(error.value)


def test_the_http2_probe_accepts_a_settings_frame(loopback_server):
    address = loopback_server(SETTINGS_FRAME)
    _check_reachable("Ray cluster", address, 2.0, http2=True)
    # Without the probe the port only has to accept.
    _check_reachable("Dask scheduler", address, 2.0)


def _listening_sockets() -> set[tuple[int, str, str, int]]:
    """(pid, process name, address, port) of every listening TCP socket of this process and its
    children."""
    import psutil

    found = set()
    for process in [psutil.Process(), *psutil.Process().children(recursive=True)]:
        try:
            for connection in process.net_connections(kind="tcp"):
                if connection.status == psutil.CONN_LISTEN:
                    address = connection.laddr
                    found.add((process.pid, process.name(), address.ip, address.port))
        except psutil.Error:  # exited meanwhile
            continue
    return found


def _is_loopback(address: str) -> bool:
    ip = ipaddress.ip_address(address)
    mapped = getattr(ip, "ipv4_mapped", None)  # [::ffff:127.0.0.1]
    return (mapped or ip).is_loopback


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["dask", "ray"])
def test_a_local_instance_listens_on_loopback_only(engine):
    pytest.importorskip("distributed" if engine == "dask" else "ray")
    # Only what the engine opens: an earlier test in this worker may have left its own listeners.
    before = _listening_sockets()
    executor = make_executor(engine, 1)
    try:
        listening = _listening_sockets() - before
        if engine == "ray":
            # Its own GCS answers the probe a --address gets.
            gcs = executor.ray._private.worker._global_node.gcs_address
            _check_reachable("Ray cluster", gcs, 10.0, http2=True)
    finally:
        executor.close()
    assert listening, "the engine started no server"
    public = sorted(item[1:] for item in listening if not _is_loopback(item[2]))
    assert not public, f"{engine} listens beyond the loopback interface: {public}"
