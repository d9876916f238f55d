"""The rig's LCM URL: only transports that carry messages, never one that writes a file.

LCM opens whatever its URL names, and only prints "invalid URL" for one it cannot parse, leaving a
dead bus behind (a hardware process would run deaf and mute, and exit 0).  Worse, ``file://...?mode=w``
is a valid URL: the bus becomes a log writer that overwrites the named file.  So the rig accepts
exactly three providers (``RIG_LCM_PROVIDERS``):

* ``udpm://ADDRESS:PORT?...``: UDP multicast, the rig's network (a multicast IPv4 address,
  224.0.0.0/4, and a port in 1..65535);
* ``tcpq://HOST:PORT``: LCM's TCP queue (a port in 1..65535);
* ``memq://``: in-process delivery, the tests' and the emulator's dry runs.

An empty URL is LCM's default (``LCM_DEFAULT_URL`` or udpm); it is checked where the bus is opened.
"""

from __future__ import annotations

import ipaddress
from urllib.parse import urlsplit

RIG_LCM_PROVIDERS = ("udpm", "tcpq", "memq")


def check_lcm_url(url: str) -> str:
    """``url`` if it is a rig LCM URL LCM can open (module docstring), else ValueError naming it."""
    if not isinstance(url, str):
        raise ValueError(f"lcm url {url!r}: expected a string")
    provider, separator, _ = url.partition("://")
    if not separator or provider not in RIG_LCM_PROVIDERS:
        raise ValueError(
            f"lcm url {url!r}: expected one of {[p + '://' for p in RIG_LCM_PROVIDERS]}"
        )
    if provider == "memq":
        return url
    parts = urlsplit(url)
    try:
        port = parts.port
    except ValueError as error:
        raise ValueError(f"lcm url {url!r}: {error}") from None
    if port is not None and not 0 < port < 65536:
        raise ValueError(f"lcm url {url!r}: port must be in 1..65535")
    if provider == "udpm":
        try:
            address = ipaddress.IPv4Address(parts.hostname or "")
        except ValueError as error:
            raise ValueError(f"lcm url {url!r}: {error}") from None
        if not address.is_multicast:
            raise ValueError(f"lcm url {url!r}: {address} is not a multicast address")
    elif not parts.hostname:
        raise ValueError(f"lcm url {url!r}: needs a host (tcpq://HOST:PORT)")
    return url
