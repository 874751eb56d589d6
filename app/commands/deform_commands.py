"""Undo commands of the deformation stage: smoothing settings (region included), reference
curves and the refitted skin weights.

A settings edit is validated in ``__init__`` (so a bad λ/μ raises before anything is pushed and
the document stays as it was); edits of one slider drag share a gesture id and merge into one
undo step.
"""

from __future__ import annotations

import dataclasses

import scipy.sparse as sp
from PySide6.QtGui import QUndoCommand

from app.commands.base import DocumentCommand
from app.core.pipeline import (
    validate_smoothing,
)
from app.document.document import Document, ReferenceCurve
from geometry.errors import GeometryError

_SMOOTHING_ID = 6001

class SetSmoothingCommand(DocumentCommand):
    """Change fields of ``document.smoothing``; edits with the same non-zero gesture id merge.

    Raises
    ------
    DualPoseError
        If the new settings are not usable (bad λ/μ, coarse size); nothing is pushed then.
    """

    def __init__(self, document: Document, *, gesture: int = 0, **fields: object) -> None:
        new = dataclasses.replace(document.state.smoothing, **fields)
        validate_smoothing(new)
        names = ", ".join(sorted(fields)) or "settings"
        super().__init__(document, f"Deformation {names}", smoothing=new)
        self.settings = new
        self.gesture = int(gesture)
        self.fields = frozenset(fields)

    def id(self) -> int:
        return _SMOOTHING_ID

    def mergeWith(self, other: QUndoCommand) -> bool:
        if (
            not isinstance(other, SetSmoothingCommand)
            or other.after is None
            or self.gesture == 0
            or other.gesture != self.gesture
            or other.fields != self.fields
        ):
            return False
        self.after = other.after
        self.changes = other.changes
        self.settings = other.settings
        return True


class SelectRegionCommand(SetSmoothingCommand):
    """A new smoothing selection (it becomes the region): one lasso or brush stroke."""

    def __init__(self, document: Document, selection: tuple[int, ...], text: str) -> None:
        super().__init__(document, region="SELECTION", selection=tuple(selection))
        self.setText(text)


class AddReferenceCurveCommand(DocumentCommand):
    """One more reference curve on a limb (paper IV-B)."""

    def __init__(self, document: Document, curve: ReferenceCurve, limb_name: str) -> None:
        sm = document.state.smoothing
        new = dataclasses.replace(sm, references=(*sm.references, curve))
        super().__init__(document, f"Reference curve on {limb_name}", smoothing=new)


class ClearReferenceCurvesCommand(DocumentCommand):
    """Remove every reference curve."""

    def __init__(self, document: Document) -> None:
        sm = document.state.smoothing
        if not sm.references:
            raise GeometryError("there is no reference curve to clear")
        super().__init__(document, "Clear reference curves",
                         smoothing=dataclasses.replace(sm, references=()))


class RefitWeightsCommand(DocumentCommand):
    """Replace the rig's skin weights by refitted ones (paper IV-C); pose and keys stay."""

    def __init__(self, document: Document, weights: sp.csr_array, text: str = "Refit skin") -> None:
        rig = document.state.rig
        if rig is None:
            raise GeometryError("there is no rig to refit: bind the skin first")
        if rig.weights is None or weights.shape != rig.weights.shape:
            raise GeometryError("the refitted weights belong to another mesh or rig; refit again")
        super().__init__(document, text, rig=rig.with_weights(sp.csr_array(weights)))
