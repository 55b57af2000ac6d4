"""The ground station: a local web page and a JSON API over the mission's mesh, or over flight
logs replayed (see docs/gcs.md).

``state`` (the one state document the page and ``GET /api/state`` share), ``live`` (a mesh
observer that keeps it current), ``replay`` (the same document from ``uavfleet fly`` logs at any
time), ``server`` (aiohttp: the page, the API, server-sent events, the guarded recall command),
``cli`` (``uavfleet gcs``). Flight side: never imports sim, the training stack or torch.
"""
