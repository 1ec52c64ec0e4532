"""Estimate: the error angle from fresh guidance, and the vector to the target (paper Section II-A).

A guidance frame heard this tick becomes the robot's fix and gives its error angle (:func:`updated_error_angle`). The
shell stores the fix with the tick, as the time the predecessor was last heard. The vector to the target, in the shared
frame, is trusted only on a fix no older than ``guidance_fresh_ticks``: after any turn of the robot, an older fix no
longer matches its heading. A GoUp robot that does not hear its new predecessor is guided by its original one, which
holds the place it goes to until it is near (paper, GoUp); on such a fix the target is that predecessor itself. Once
near its target (:func:`taking_place`) a GoUp robot has taken the place, and its partner may go down to the label it
left, guided by it.
"""

from __future__ import annotations

import math

from agent import navigation as nav
from agent.fsm import State
from agent.params import FirmwareParams
from agent.state import FirmwareState, GuidanceFix
from agent.tree import Tree

ORIGIN = (0.0, 0.0)


def updated_error_angle(params: FirmwareParams, guidance: GuidanceFix, error_angle_rad: float | None) -> float:
    """The error angle after a guidance frame: from the frame, unless the predecessor is too close for its bearing
    to mean anything and we already have one."""
    if guidance.range_to_pred_cm >= params.min_pred_range_cm or error_angle_rad is None:
        return nav.error_angle(
            guidance.bearing_to_pred_rad, guidance.bearing_from_pred_rad, guidance.pred_error_angle_rad
        )
    return error_angle_rad


def target_shared(tree: Tree, params: FirmwareParams, s: FirmwareState, t: int) -> tuple[float, float] | None:
    """The vector to this robot's target in the shared frame, when fresh guidance allows it."""
    fix, e = s.fix, s.error_angle_rad
    if fix is None or e is None or s.label <= 0 or t - fix.tick > params.guidance_fresh_ticks:
        return None
    # going up on our original predecessor's guidance: it still stands on the place we go to
    offset = ORIGIN if s.state is State.GO_UP and fix.pred_id == s.partner_id else tree.offset_cm(s.label)
    return nav.target_vector_shared(fix.range_to_pred_cm, fix.bearing_to_pred_rad, e, offset)


def taking_place(tree: Tree, params: FirmwareParams, s: FirmwareState, t: int) -> bool:
    """GoUp, within ``taking_place_cm`` of the target on fresh guidance from the new predecessor: the robot has
    taken its original predecessor's place (condition (7) for the partner), which may now go down, guided by it."""
    if s.state is not State.GO_UP or s.fix is None or s.fix.pred_id == s.partner_id:
        return False
    target = target_shared(tree, params, s, t)
    return target is not None and math.hypot(*target) < params.taking_place_cm


def arrived(params: FirmwareParams, target: tuple[float, float] | None) -> bool:
    """Within the arrival tolerance of the target on both axes of the shared frame."""
    tol = params.arrive_tolerance_cm
    return target is not None and abs(target[0]) < tol and abs(target[1]) < tol
