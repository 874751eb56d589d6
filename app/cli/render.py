"""``dualpose render PROJECT -o frames/`` (or ``-o walk.mp4``): the project's animation.

Renders without a display (an off-screen VTK window: EGL or Mesa) every frame of the timeline's
range (or ``--start``/``--end``), the key-poses interpolated as in the window (paper III-C) and
the mesh deformed by the project's method (the Deformation dock's: LBS, DQS, full-resolution
Taubin or dual-resolution, with its region and reference curves; ``--method`` overrides it),
into a folder of ``frame_NNNN.png`` or, when the output
ends in a video suffix, one video file at the timeline's frame rate (:mod:`app.media`).  The camera
is the project's saved view, or the window's Home view (the whole character from its front).
The drawing is :class:`app.core.render.FrameRenderer`'s, as in the window's clean render.
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

from app.core.pipeline import METHODS, prepare_state, with_method
from app.core.render import FrameRenderer, document_camera
from app.document.document import Timeline
from app.document.project_io import MAX_FRAME, load_project
from app.media import VIDEO_FORMATS, is_video, open_sink
from geometry.atomic import check_folder_writable, check_writable
from geometry.errors import DualPoseError

logger = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("project", metavar="PROJECT", help="a .dualpose project")
    parser.add_argument("-o", "--output", required=True, metavar="FOLDER_OR_VIDEO",
                        help="folder of the PNG frames (created if missing), or a video file "
                             f"({', '.join(VIDEO_FORMATS)})")
    parser.add_argument("--fps", type=float,
                        help="frame rate of a video (default: the timeline's)")
    parser.add_argument("--method", choices=tuple(METHODS),
                        help="deformation method (default: the project's)")
    parser.add_argument("--size", default="960x720", metavar="WxH", help="image size")
    parser.add_argument("--start", type=int, help="first frame (default: the timeline's)")
    parser.add_argument("--end", type=int, help="last frame (default: the timeline's)")


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise DualPoseError(f"--size must look like 960x720, got {text!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise DualPoseError(f"--size {w}x{h} is out of range (16 to 8192 a side)")
    return w, h


def _check_output(out: Path) -> None:
    """Refuse an output the render could not write, before any work: a video's folder must
    take a file; a folder of frames must exist and take files, or be creatable."""
    if is_video(out):
        check_writable(out)
        return
    folder = out
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise DualPoseError(f"cannot create the output folder {out}: {folder} is not a folder")
    check_folder_writable(folder, what=f"the frames into {folder}")


def quiet_vtk(verbose: bool) -> None:
    """Keep VTK's own log lines (e.g. "bad X server connection" without a display) off stderr.

    VTK writes them from C++, past Python's logging; ``--verbose`` lets them through.
    """
    from vtkmodules.vtkCommonCore import vtkLogger, vtkObject

    if verbose:
        return
    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
    vtkObject.GlobalWarningDisplayOff()


def _frame_range(args: argparse.Namespace, t: Timeline) -> tuple[int, int]:
    """``--start``/``--end`` (default: the timeline's), checked as the timeline's range is."""
    start = t.start if args.start is None else args.start
    end = t.end if args.end is None else args.end
    if end < start:
        raise DualPoseError(f"the frame range {start}..{end} is empty")
    if not -MAX_FRAME <= start <= end <= MAX_FRAME:
        raise DualPoseError(f"the frame range {start}..{end} must lie within "
                            f"-{MAX_FRAME}..{MAX_FRAME}, as the timeline's does")
    return start, end


def run(args: argparse.Namespace) -> int:
    src, out = Path(args.project), Path(args.output)
    size = _size(args.size)
    _check_output(out)
    state = load_project(src)
    if state.mesh is None:
        raise DualPoseError(f"{src.name} holds no mesh to render")
    t = state.timeline
    start, end = _frame_range(args, t)
    t0 = time.perf_counter()
    mesh, rig = state.mesh, state.rig
    prepared = None
    if rig is not None and rig.weights is not None and rig.weights.shape[0] == mesh.n_vertices:
        state = with_method(state, args.method)
        prepared = prepare_state(state)
    frames = range(start, end + 1)
    digits = max(4, len(str(end)))
    sink = open_sink(out, fps=t.fps if args.fps is None else args.fps, digits=digits)
    quiet_vtk(args.verbose)
    try:
        with FrameRenderer(state, document_camera(state, size), prepared=prepared) as renderer:
            for frame in frames:
                sink.write(frame, renderer.image(frame))
        sink.close()
    except BaseException:
        sink.abort()
        raise
    print(f"{src.name}: {len(frames)} frames ({start}..{end}) at {size[0]}x{size[1]}, "
          f"{time.perf_counter() - t0:.2f} s -> {out}")
    return 0
