"""Live navigation: tracked device positions over OpenIGTLink (or JSON over WebSocket) mapped onto
an unfold and shown in a browser (extra ``live``).

* :mod:`~cardiac_unfold.live.igtl` — the OpenIGTLink codec (TRANSFORM, POSITION, POINT) and framer;
* :mod:`~cardiac_unfold.live.mapper` — positions → map through the unfold's one ``UnfoldMap``;
* :mod:`~cardiac_unfold.live.server` — the asyncio server (OpenIGTLink, HTTP, WebSocket, page);
* :mod:`~cardiac_unfold.live.replay` — send a recorded trace at its recorded rate.
"""
