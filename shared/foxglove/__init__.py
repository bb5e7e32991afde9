"""Foxglove views of liftnav data: logs exported to Foxglove-ready MCAP, a live WebSocket server.

- ``jsonmirror``: every liftnav message as JSON with a JSON schema Foxglove's parser accepts.
- ``timebase``: the deployment's clock (sim or wall) for a log's receive times.
- ``derive`` / ``scene``: liftnav messages -> Foxglove's well-known schemas (scan, grid, transform
  tree, poses, scene entities, camera image, mission log), as pure functions and a small state.
- ``channels``: topic names and the foxglove-sdk channels one conversion writes to.
- ``export``: ``liftnav log export --format foxglove``; ``live``: ``liftnav view``.

Only the command functions import this package's heavy parts (foxglove-sdk), so ``liftnav --help``
stays cheap.
"""
