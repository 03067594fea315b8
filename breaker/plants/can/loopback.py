"""A CAN bus that crosses processes on this machine: python-can-remote's server on 127.0.0.1.

The server holds a python-can ``virtual`` bus; every process connects to it with python-can's
``remote`` interface (``can.Bus(interface="remote", channel="ws://127.0.0.1:PORT/")``) and
hears every other process's frames, not its own, as on a wire. It binds the loopback address
only: the bus carries valve commands, and python-can-remote has no authentication. It stands
for a real bus; on a machine, use socketcan (``ip link set can0 up type can bitrate 250000``,
then ``--interface socketcan --channel can0``) and no server.

Why this transport: measured here (SYNC out, eight answers back, 500 rounds), python-can-remote
took 0.53 ms median / 2.5 ms p99, python-can's ``udp_multicast`` 0.67 / 5.9 ms; multicast
needs no server but sends on the network interface (the LAN sees the frames), the remote server
can be held to 127.0.0.1.
"""

from __future__ import annotations

import logging
import threading
from typing import Any

from breaker.errors import InvalidParameter, PlantError

log = logging.getLogger(__name__)

#: Addresses the bus server may listen on.
LOOPBACK = ("127.0.0.1", "::1", "localhost")


class BusServer:
    """python-can-remote's server over a virtual bus, on a thread, bound to the loopback.

    Args:
        port: TCP port (0: a free one, see :attr:`url`).
        host: A loopback address.
        channel: The virtual bus inside the server.

    Raises:
        InvalidParameter: ``host`` is not a loopback address.
        PlantError: python-can-remote is missing or the port cannot be bound.
    """

    def __init__(self, port: int = 0, host: str = "127.0.0.1", channel: str = "breaker"):
        if host not in LOOPBACK:
            raise InvalidParameter("host", host, f"a loopback address ({', '.join(LOOPBACK)}): the bus has no authentication")
        try:
            from can_remote import RemoteServer
        except ImportError as err:
            raise PlantError("the loopback CAN bus needs python-can-remote (pip install python-can-remote)") from err
        config: dict[str, Any] = {"interface": "virtual", "channel": channel}
        try:
            self._server = RemoteServer(host, port, **config)
        except OSError as err:
            raise PlantError(f"cannot listen on {host}:{port}: {err}") from err
        self.host = host
        self.port = int(self._server.server_port)
        self._thread = threading.Thread(target=self._server.serve_forever, kwargs={"poll_interval": 0.05},
                                        name="can-bus-server", daemon=True)
        self._thread.start()
        self._closed = False

    @property
    def url(self) -> str:
        """The channel for ``--interface remote``."""
        return f"ws://{self.host}:{self.port}/"

    def close(self) -> None:
        """Stop serving. Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        self._server.shutdown()
        self._server.server_close()
        self._thread.join(2.0)

    def __enter__(self) -> BusServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
