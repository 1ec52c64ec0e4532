"""Navigation with range and bearing only (paper Sections II-A and IV-B), as pure functions.

Theory of operation. Every robot has its own frame: bearing 0 is its forward axis, counter-clockwise positive. The
tree's bearings are given in a shared reference direction that no robot can sense. A robot's *error angle* e is the
offset between the two: a direction with shared bearing phi is seen by the robot at local bearing phi + e. The station
(the tree's root) defines the shared direction, so its error angle is 0.

A predecessor p measures its successor s at local bearing b_sp, and sends it in a guidance frame with its own error
angle e_p. s measures p at local bearing b_ps. The shared bearing from p to s and the one from s to p differ by pi, so::

    e_s = b_ps - b_sp + e_p - pi                                        (paper II-A, both cases at once)

The vector from s to its target, in the shared frame, is the vector to p plus the tree's offset of s's label from p.
Adding e_s rotates it into s's frame. :func:`wheel_speeds` maps a local control vector u to differential-drive wheel
speeds (the paper's f(.)).
"""

from __future__ import annotations

import math
from typing import Final

TWO_PI: Final = 2.0 * math.pi


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % TWO_PI - math.pi


def error_angle(bearing_to_pred_rad: float, bearing_from_pred_rad: float, pred_error_angle_rad: float) -> float:
    """The successor's error angle from its own bearing to p, p's bearing to it, and p's error angle."""
    return wrap_pi(bearing_to_pred_rad - bearing_from_pred_rad + pred_error_angle_rad - math.pi)


def target_vector_shared(
    range_to_pred_cm: float,
    bearing_to_pred_rad: float,
    error_angle_rad: float,
    offset_cm: tuple[float, float],
) -> tuple[float, float]:
    """The vector from the robot to its target, in the shared reference frame (x, y in cm)."""
    shared_bearing = bearing_to_pred_rad - error_angle_rad
    return (
        range_to_pred_cm * math.cos(shared_bearing) + offset_cm[0],
        range_to_pred_cm * math.sin(shared_bearing) + offset_cm[1],
    )


def shared_to_local(vector: tuple[float, float], error_angle_rad: float) -> tuple[float, float]:
    """Rotate a shared-frame vector into the robot's own frame."""
    c, s = math.cos(error_angle_rad), math.sin(error_angle_rad)
    return (c * vector[0] - s * vector[1], s * vector[0] + c * vector[1])


def polar(range_cm: float, bearing_rad: float) -> tuple[float, float]:
    return (range_cm * math.cos(bearing_rad), range_cm * math.sin(bearing_rad))


def orbit_force(
    neighbours: list[tuple[float, float]], orbit_distance_cm: float, tangential: float
) -> tuple[float, float]:
    """The Free/Asking force field of Section IV-B in the robot's frame.

    ``neighbours`` are (range_cm, bearing_rad) of robots in the pattern (Joining or Joined). The radial term pulls
    the robot to ``orbit_distance_cm`` (d_o) from each of them; the tangential term, at right angles, moves it
    around the pattern with strength ``tangential * orbit_distance_cm`` (d_m).
    """
    if not neighbours:
        return (0.0, 0.0)
    fx = fy = 0.0
    d_m = tangential * orbit_distance_cm
    for range_cm, bearing in neighbours:
        radial = range_cm - orbit_distance_cm
        c, s = math.cos(bearing), math.sin(bearing)
        fx += radial * c - d_m * s  # (bearing + pi/2) unit vector is (-s, c)
        fy += radial * s + d_m * c
    k = len(neighbours)
    return (fx / k, fy / k)


def repulsion(obstacles: list[tuple[float, float]], safety_distance_cm: float, gain: float) -> tuple[float, float]:
    """Push away from every obstacle (range_cm, bearing_rad) closer than the safety distance."""
    fx = fy = 0.0
    for range_cm, bearing in obstacles:
        if range_cm < safety_distance_cm:
            push = gain * (safety_distance_cm - range_cm)
            fx -= push * math.cos(bearing)
            fy -= push * math.sin(bearing)
    return (fx, fy)


def wheel_speeds(
    u: tuple[float, float],
    max_speed_cm_s: float,
    wheel_base_cm: float,
    heading_gain: float,
    distance_gain: float,
) -> tuple[float, float]:
    """Map a local control vector u (cm) to (left, right) wheel speeds in cm/s.

    Turn toward u in proportion to the heading error; drive forward in proportion to |u|, scaled by how well the
    robot faces u (no forward motion while facing away). The pair is scaled so no wheel exceeds the maximum.
    """
    distance = math.hypot(u[0], u[1])
    if distance < 1e-9:
        return (0.0, 0.0)
    heading_error = math.atan2(u[1], u[0])
    facing = math.cos(heading_error)
    forward = min(max_speed_cm_s, distance_gain * distance) * facing if facing > 0.0 else 0.0
    turn = heading_gain * heading_error * wheel_base_cm / 2.0  # cm/s difference per wheel
    left, right = forward - turn, forward + turn
    peak = max(abs(left), abs(right))
    if peak > max_speed_cm_s:
        scale = max_speed_cm_s / peak
        left, right = left * scale, right * scale
    return (left, right)
