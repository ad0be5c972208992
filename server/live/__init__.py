"""Live streams: the events WebSocket, camera previews and the viser 3D view behind its proxy.

Modules (each imported where it is used, so importing the package stays cheap):

- :mod:`.cameras`: Live camera previews for the Setup page: one worker thread per camera.
- :mod:`.event_schema`: One typed schema per live event, checked on send and exported for the pages.
- :mod:`.events`: Live events: one WebSocket per browser carries device health, run state, alarms and progress.
- :mod:`.scene_geometry`: Geometry for the 3D view: the rig's frame, tank, measured region, meshes, colours.
- :mod:`.view3d`: The station's 3D view: one ``viser.ViserServer`` on 127.0.0.1, reached only through the proxy.
- :mod:`.viser_proxy`: ``/viser/``: the 3D view's HTTP and WebSocket traffic, proxied to viser on 127.0.0.1.
- :mod:`.websocket`: The live-events WebSocket ``/api/events`` (one per browser; see …
"""

__all__ = ["cameras", "event_schema", "events", "scene_geometry", "view3d", "viser_proxy", "websocket"]
