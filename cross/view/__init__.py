"""``cross view``: a web page that shows a running match, or plays a truth recording.

It needs only what ``cross`` already knows (the message types and the pitch), so it lives in
the runtime, not above it: a base station with the runtime installed can watch its robots. The
page's files are package data (``cross/view/static``), plain HTML, CSS and JavaScript with no
build step and nothing fetched from elsewhere. See docs/view.md.

- :mod:`cross.view.app`: the command, its checks, the push loop;
- :mod:`cross.view.live`: the zenoh side (subscriptions, latest-value slots, the state frame);
- :mod:`cross.view.sources`: which keys the viewer reads (the view stream, or every message);
- :mod:`cross.view.snapshot`, :mod:`cross.view.stream`: the view stream ``cross/sim/view`` and
  its publisher, which the simulator's process runs (at most 20 snapshots a second, only while
  watched);
- :mod:`cross.view.replay`: reading a truth recording;
- :mod:`cross.view.server`, :mod:`cross.view.websocket`: HTTP and RFC 6455 on the standard library.
"""
