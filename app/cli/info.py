"""``dualpose info MESH [--json]``: the validation report of a mesh file.

Exit status 0 for a readable mesh, even one with problems (they are listed); an unreadable file
raises :class:`geometry.errors.MeshReadError`, which the entry point turns into one line on stderr
and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from geometry.errors import MeshReadError

#: Rows of the human-readable table: (label, report key).
_ROWS: tuple[tuple[str, str], ...] = (
    ("vertices", "n_vertices"),
    ("faces", "n_faces"),
    ("edges", "n_edges"),
    ("connected parts", "n_components"),
    ("boundary edges", "n_boundary_edges"),
    ("holes", "n_holes"),
    ("non-manifold edges", "n_nonmanifold_edges"),
    ("non-manifold vertices", "n_nonmanifold_vertices"),
    ("degenerate faces", "n_degenerate_faces"),
    ("duplicate faces", "n_duplicate_faces"),
    ("duplicate vertices", "n_duplicate_vertices"),
    ("unreferenced vertices", "n_unreferenced_vertices"),
    ("NaN/inf vertices", "n_nonfinite_vertices"),
    ("watertight", "watertight"),
    ("consistently oriented", "consistently_oriented"),
    ("outward", "outward"),
    ("genus", "genus"),
    ("surface area", "surface_area"),
    ("volume", "volume"),
    ("bounding box diagonal", "bbox_diagonal"),
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "mesh",
        nargs="+",
        help="mesh file (OBJ, PLY, STL, OFF, glTF/GLB); with several files --json prints a list",
    )
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument(
        "--no-repair-preview",
        action="store_true",
        help="do not list what the default repair would change (faster on huge meshes)",
    )


def run(args: argparse.Namespace) -> int:
    paths = [args.mesh] if isinstance(args.mesh, str | Path) else list(args.mesh)
    preview = not args.no_repair_preview
    if len(paths) == 1:
        data = collect(Path(paths[0]), repair_preview=preview)
        text = json.dumps(_json_safe(data), indent=2, allow_nan=False) if args.json \
            else format_table(data)
        return _emit(text)
    # several files: report each readable one, name each unreadable one on stderr, exit 2 if any
    reports, failed = [], False
    for p in paths:
        try:
            reports.append(collect(Path(p), repair_preview=preview))
        except MeshReadError as exc:
            print(f"dualpose info: error: {exc}", file=sys.stderr)
            failed = True
    if args.json:
        text = json.dumps(_json_safe(reports), indent=2, allow_nan=False)
    else:
        text = "\n\n".join(format_table(d) for d in reports)
    _emit(text)
    return 2 if failed else 0


def _emit(text: str) -> int:
    try:
        print(text)
        sys.stdout.flush()
    except BrokenPipeError:  # `dualpose info x.obj | head`
        pass
    return 0


def collect(path: Path, *, repair_preview: bool = True) -> dict[str, Any]:
    """Everything ``info`` prints, as plain types: file facts, the report, the repair preview."""
    from geometry.io.meshio import load_mesh
    from geometry.repair import repair_mesh
    from geometry.validate import validate_mesh

    try:
        mesh = load_mesh(path)
        report = validate_mesh(mesh)
        repairs = repair_mesh(mesh).records if repair_preview else ()
    except (MemoryError, UnicodeError, OSError) as exc:  # belt and braces: never a traceback
        raise MeshReadError(f"{path}: cannot be read ({exc.__class__.__name__}: {exc})") from None
    out: dict[str, Any] = {
        "file": str(path),
        "bytes": path.stat().st_size,
        "format": path.suffix.lower().lstrip("."),
        "summary": report.summary(),
    }
    out.update(report.to_dict())
    if repair_preview:
        out["repairs_on_open"] = [
            {"name": r.name, "count": r.count, "message": r.message} for r in repairs
        ]
    return out


def format_table(data: dict[str, Any]) -> str:
    """The report as an aligned two-column table with the problems below."""
    lines = [f"{data['file']}  ({data['bytes']:,} bytes, {data['format'].upper()})"]
    width = max(len(label) for label, _ in _ROWS)
    for label, key in _ROWS:
        lines.append(f"  {label:<{width}}  {_fmt(data[key])}")
    sizes = data["component_sizes"]
    if len(sizes) > 1:
        shown = ", ".join(f"{s:,}" for s in sizes[:8]) + (" ..." if len(sizes) > 8 else "")
        lines.append(f"  {'faces per part':<{width}}  {shown}")
    lo, hi = data["bbox_min"], data["bbox_max"]
    lines.append(
        f"  {'bounding box':<{width}}  "
        f"[{', '.join(_fmt(x) for x in lo)}] .. [{', '.join(_fmt(x) for x in hi)}]"
    )
    problems = data["problems"]
    if problems:
        lines.append("Problems:")
        lines.extend(f"  - {p}" for p in problems)
    else:
        lines.append("No problems found.")
    repairs = data.get("repairs_on_open")
    if repairs:
        lines.append("Repairs on open: " + "; ".join(r["message"] for r in repairs))
    return "\n".join(lines)


def _fmt(value: Any) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return f"{value:,}"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value
