"""The meshcat server, bound to loopback only.

meshcat's own server (``python -m meshcat.servers.zmqserver``) listens for the browser on every
interface (``0.0.0.0`` and ``::``); the 3-D view of a machine must not. Run as a module, this
starts the same server with its web socket bound to ``127.0.0.1`` (its zmq socket already is);
:func:`start_loopback_server` starts it as a subprocess, as meshcat itself does.
"""

from __future__ import annotations

import atexit
import os
import subprocess
import sys
from typing import Any

#: The only address the meshcat server listens on.
HOST = "127.0.0.1"


def start_loopback_server() -> tuple[subprocess.Popen[bytes], str, str]:
    """Start the meshcat server on loopback: (process, zmq address, web address).

    Raises:
        RuntimeError: The server exited before saying where it listens.
    """
    proc = subprocess.Popen(
        [sys.executable, "-u", "-m", "breaker.viz.meshcat_server"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=dict(os.environ), start_new_session=True,
    )
    urls: dict[str, str] = {}
    out = proc.stdout
    while len(urls) < 2 and out is not None:
        line = out.readline().decode("utf-8", "replace").strip()
        if not line and proc.poll() is not None:
            _, err = proc.communicate()
            raise RuntimeError(
                f"the meshcat server exited with status {proc.returncode}: {err.decode(errors='replace')[-300:]}"
            )
        key, _, value = line.partition("=")
        if key in ("zmq_url", "web_url"):
            urls[key] = value
    atexit.register(_stop, proc)  # as meshcat does: a preview never closed still ends its server
    return proc, urls["zmq_url"], urls["web_url"]


def _stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.kill()
        proc.wait(timeout=10)


def _serve() -> None:
    import tornado.web
    from meshcat.servers import zmqserver

    listen = tornado.web.Application.listen

    def loopback_listen(self: Any, port: int, address: str | None = None, **kwargs: Any) -> Any:
        return listen(self, port, HOST, **kwargs)

    tornado.web.Application.listen = loopback_listen  # type: ignore[method-assign]
    sys.argv = sys.argv[:1]
    zmqserver.main()


if __name__ == "__main__":
    _serve()
