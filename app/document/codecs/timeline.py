"""The timeline in a project: frame range, rate, current frame and looping, one JSON object."""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

from app.document.codecs.base import Check, Codec, Reader, Writer, boolean, integer, real, settings
from app.document.document import DocumentState, Timeline

#: frame numbers (timeline, key-poses) lie in -MAX_FRAME..MAX_FRAME, as the timeline's boxes
#: allow (widgets/timeline.py): at most 200,001 frames to render or export
MAX_FRAME = 100_000
#: frames per second, as the timeline's box allows
FPS_RANGE = (1.0, 240.0)
#: a frame number
FRAME = integer(-MAX_FRAME, MAX_FRAME)

#: How each stored field is checked (adding a field to Timeline is one line here; a test checks
#: that none is left out).
TIMELINE_FIELDS: dict[str, Check] = {
    "start": FRAME,
    "end": FRAME,
    "fps": real(*FPS_RANGE),
    "current": FRAME,
    "loop": boolean,
}


def _encode(timeline: Timeline, w: Writer) -> dict[str, Any]:
    return asdict(timeline)


def _decode(r: Reader, d: Any, loaded: DocumentState) -> Timeline:
    timeline = settings(r, d, Timeline, "timeline", TIMELINE_FIELDS)
    if timeline.end < timeline.start:
        raise r.fail(f"the timeline ends ('timeline.end' {timeline.end}) before it starts "
                     f"('timeline.start' {timeline.start})")
    return timeline


TIMELINE = Codec("timeline", _encode, _decode, absent=dict)
