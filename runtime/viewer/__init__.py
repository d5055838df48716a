"""The live view: a web page showing a running mission, fed by the broker's state stream.

runtime.viewer.feed subscribes to the stream over Zenoh (runtime.state_stream) and keeps the
latest state and the curves so far; runtime.viewer.server serves the page (page.html) and
pushes every new state to it (server-sent events) through aiohttp.
"""
