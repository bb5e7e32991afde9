"""A second process for the system tests: decodes everything under liftnav/** (except its own
echo/ subtree) and republishes the re-encoded message under liftnav/echo/...; counts payloads that
do not decode in its Health (liftnav/health/echo_peer/<id>) and never stops because of them.

    python -m tests.system.echo_peer ENDPOINT ID
"""

from __future__ import annotations

import signal
import sys
import threading

from shared import keys
from shared.bus import ZenohBus
from shared.codec import DecodeError, decode_any, encode
from shared.node import Node

ECHO = f"{keys.ROOT}/echo"


def main(endpoint: str, ident: str) -> None:
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    bus = ZenohBus.connect(endpoint, wait_s=20)
    node = Node(bus, "echo_peer", ident)

    def on(key: str, payload: bytes) -> None:
        if key.startswith(ECHO) or key.startswith(f"{keys.ROOT}/health/echo_peer"):
            return
        try:
            msg = decode_any(payload, key)
        except DecodeError as exc:
            node.stats.decode_error(key, exc)
            node.tick(force=True)
            return
        node.stats.msgs_in[key] += 1
        bus.publish(keys.remap(key, keys.ROOT, ECHO), encode(msg))

    bus.subscribe(keys.ALL, on)
    node.activate()
    while not stop.wait(0.2):
        node.tick()
    node.close()
    bus.close()


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
