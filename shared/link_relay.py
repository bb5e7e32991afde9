"""A TCP relay that stands for the network link between a robot's router and its building's, on
one machine: ``python -m shared.link_relay --listen 127.0.0.3:7451 --to 127.0.0.2:7450``.

The robot's router connects to the relay, the relay to the building's router. Stopping the
relay (``supervisorctl stop r1:link``, or SIGTERM) drops the link as a robot driving out of
Wi-Fi range would: both routers see the connection close; the robot's router keeps its own
clients connected to each other and retries the link until the relay is back. ``LinkRelay``
runs in a thread of its own for tests, with ``cut()`` and ``restore()``.
"""

from __future__ import annotations

import argparse
import logging
import selectors
import signal
import socket
import sys
import threading

log = logging.getLogger("liftnav.link")
BUF = 256 * 1024


def _hostport(text: str) -> tuple[str, int]:
    host, _, port = text.removeprefix("tcp/").removeprefix("tls/").rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"{text!r}: write HOST:PORT, e.g. 127.0.0.3:7451")
    return host, int(port)


class LinkRelay:
    """Relays every TCP connection made to ``listen`` to ``to`` while the link is up."""

    def __init__(self, listen: str, to: str) -> None:
        self.listen, self.to = _hostport(listen), _hostport(to)
        self._stop = threading.Event()
        self._up = threading.Event()
        self._pairs: list[tuple[socket.socket, socket.socket]] = []
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self.connections = 0

    def start(self) -> LinkRelay:
        self._up.set()
        self._thread = threading.Thread(target=self.run, name="link-relay", daemon=True)
        self._thread.start()
        return self

    def cut(self) -> None:
        """Drop every relayed connection and refuse new ones until ``restore``."""
        self._up.clear()
        with self._lock:
            for a, b in self._pairs:
                for s in (a, b):
                    try:
                        s.shutdown(socket.SHUT_RDWR)
                    except OSError:
                        pass

    def restore(self) -> None:
        self._up.set()

    def stop(self) -> None:
        self._stop.set()
        self.cut()
        if self._thread is not None:
            self._thread.join(5)

    def run(self) -> None:
        self._up.set()
        server = socket.create_server(self.listen, reuse_port=False)
        server.setblocking(False)
        sel = selectors.DefaultSelector()
        sel.register(server, selectors.EVENT_READ, None)
        peer_of: dict[socket.socket, socket.socket] = {}
        try:
            while not self._stop.is_set():
                for key, _ in sel.select(0.1):
                    sock = key.fileobj
                    if sock is server:
                        self._accept(server, sel, peer_of)
                    else:
                        self._forward(sock, sel, peer_of)  # type: ignore[arg-type]
                if not self._up.is_set():
                    for s in list(peer_of):
                        self._close(s, sel, peer_of)
        finally:
            for s in list(peer_of):
                self._close(s, sel, peer_of)
            server.close()

    def _accept(self, server: socket.socket, sel, peer_of: dict) -> None:
        try:
            client, _ = server.accept()
        except BlockingIOError:
            return
        if not self._up.is_set():
            client.close()  # the link is down: nothing gets through
            return
        try:
            upstream = socket.create_connection(self.to, timeout=2.0)
        except OSError as exc:
            log.debug("upstream %s:%d refused: %s", *self.to, exc)
            client.close()
            return
        for s in (client, upstream):
            s.setblocking(False)
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            sel.register(s, selectors.EVENT_READ, None)
        peer_of[client], peer_of[upstream] = upstream, client
        with self._lock:
            self._pairs.append((client, upstream))
        self.connections += 1

    def _forward(self, sock: socket.socket, sel, peer_of: dict) -> None:
        try:
            data = sock.recv(BUF)
        except BlockingIOError:
            return
        except OSError:
            data = b""
        peer = peer_of.get(sock)
        if not data or peer is None:
            self._close(sock, sel, peer_of)
            return
        try:
            peer.setblocking(True)
            peer.sendall(data)
            peer.setblocking(False)
        except OSError:
            self._close(sock, sel, peer_of)

    def _close(self, sock: socket.socket, sel, peer_of: dict) -> None:
        peer = peer_of.pop(sock, None)
        for s in (sock, peer):
            if s is None:
                continue
            peer_of.pop(s, None)
            try:
                sel.unregister(s)
            except (KeyError, ValueError):
                pass
            s.close()
        with self._lock:
            self._pairs = [(a, b) for a, b in self._pairs if a is not sock and b is not sock]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m shared.link_relay", description=__doc__.splitlines()[0]
    )
    p.add_argument(
        "--listen",
        required=True,
        help="HOST:PORT (or tcp/HOST:PORT) the robot's router connects to",
    )
    p.add_argument(
        "--to", required=True, help="HOST:PORT (or tcp/HOST:PORT) of the building's router"
    )
    args = p.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO, stream=sys.stderr, format="%(asctime)s link %(levelname)s %(message)s"
    )
    try:
        relay = LinkRelay(args.listen, args.to)
    except ValueError as exc:
        print(f"link_relay: error: {exc}", file=sys.stderr)
        return 2
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: relay._stop.set())
    log.info("link %s:%d -> %s:%d up", *relay.listen, *relay.to)
    relay.run()
    log.info("link down (stopped)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
