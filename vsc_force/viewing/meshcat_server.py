"""A meshcat server that listens on 127.0.0.1 only.

meshcat-python's server binds its ZeroMQ socket to ``tcp://127.0.0.1`` but calls
tornado's ``Application.listen(port)`` without an address, so its web and websocket
server accepts connections on every network interface. :class:`LocalMeshcatServer`
runs the same server (``meshcat.servers.zmqserver.ZMQWebSocketBridge``) in a child
process, with the web server bound to :data:`HOST` too, and with its answer to
``Visualizer.wait()`` fixed (meshcat's leaves the server deaf to the next command).

Run by hand with ``python -m vsc_force.viewing.meshcat_server``; it prints ``zmq_url=...`` and
``web_url=...`` like ``meshcat-server``.
"""

from __future__ import annotations

import contextlib
import functools
import subprocess
import sys
import threading
import time

from ..exceptions import ViewerServerError

HOST = "127.0.0.1"
"""The only address the server listens on."""


class LocalMeshcatServer:
    """A meshcat server child process bound to 127.0.0.1; a context manager.

    Args:
        timeout: Seconds to wait for the server to report its URLs.

    Attributes:
        zmq_url: ZeroMQ URL for ``meshcat.Visualizer(zmq_url=...)``.
        web_url: Page to open in a browser.

    Raises:
        ViewerServerError: The server did not start.
    """

    def __init__(self, timeout: float = 30.0):
        self.process = subprocess.Popen(
            [sys.executable, "-u", "-m", "vsc_force.viewing.meshcat_server"],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
            start_new_session=True)
        urls: dict[str, str] = {}
        deadline = time.monotonic() + timeout
        while len(urls) < 2:
            line = self.process.stdout.readline()
            if not line:
                if self.process.poll() is not None or time.monotonic() > deadline:
                    self.close()
                    raise ViewerServerError("the meshcat server exited before reporting its "
                                            f"URLs (exit code {self.process.poll()})")
                continue
            key, _, value = line.strip().partition("=")
            if key in ("zmq_url", "web_url"):
                urls[key] = value
        self.zmq_url = urls["zmq_url"]
        self.web_url = urls["web_url"]
        # Keep reading the server's output so that it never blocks on a full pipe.
        threading.Thread(target=self._drain, daemon=True).start()

    def _drain(self) -> None:
        try:
            for _ in self.process.stdout:
                pass
        except (OSError, ValueError):  # closed by close()
            pass

    def close(self) -> None:
        """Stop the server process."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()

    def __enter__(self) -> LocalMeshcatServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def main() -> None:
    """Run a meshcat server whose web server and ZeroMQ socket listen on 127.0.0.1."""
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class LocalBridge(ZMQWebSocketBridge):
        def make_app(self):
            app = super().make_app()
            app.listen = functools.partial(app.listen, address=HOST)
            return app

        def wait_for_websockets(self):
            # meshcat answers "wait" on the raw ZeroMQ socket from a timer callback, which
            # leaves its ZMQStream deaf to the next request (the client then hangs);
            # answering through the stream keeps it listening.
            if self.websocket_pool:
                self.zmq_stream.send(b"ok")
            else:
                self.ioloop.call_later(0.1, self.wait_for_websockets)

    bridge = LocalBridge(host=HOST)
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}")
    with contextlib.suppress(KeyboardInterrupt):
        bridge.run()


if __name__ == "__main__":
    main()
