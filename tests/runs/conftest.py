"""Fixtures of the sweep tests: loopback servers that stand in for a cluster's address."""

from __future__ import annotations

import socket
import threading

import pytest


@pytest.fixture
def loopback_server():
    """A factory of 127.0.0.1 ports: ``loopback_server(reply)`` returns the address "127.0.0.1:PORT"
    of a port that answers every connection with ``reply`` (None: accepts and never answers; empty:
    accepts, then closes it). Every server and connection is closed when the test ends."""
    servers, connections = [], []

    def make(reply: bytes | None = None) -> str:
        server = socket.socket()
        server.bind(("127.0.0.1", 0))
        server.listen(8)
        servers.append(server)

        def serve():
            while True:
                try:
                    connection = server.accept()[0]
                except OSError:  # closed
                    return
                connections.append(connection)
                if reply is not None:
                    connection.recv(64)
                    connection.sendall(reply)
                    if not reply:
                        connection.close()

        threading.Thread(target=serve, daemon=True).start()
        return f"127.0.0.1:{server.getsockname()[1]}"

    yield make
    for item in servers + connections:
        item.close()
