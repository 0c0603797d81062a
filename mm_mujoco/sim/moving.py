"""Moving obstacles in the MuJoCo model: mocap bodies on the schedule of :mod:`mm_mujoco.lbcs.motion`.

A moving ellipse ``i`` is the mocap body ``moving_ellipse{i}`` (its frame at the ellipse centre,
yawed by ψ(t)) holding the geom ``ellipse{i}``; a moving rod ``k`` the mocap body ``moving_rod{k}``
(its frame at the rod's midpoint, at the arm plane) holding the capsule ``rod{k}``. Fixed
obstacles stay geoms of the static body ``environment``. Each moving body has a contact sensor
``robot_contacts_<body>`` right after ``robot_contacts``, so the robot's contacts with fixed and
moving obstacles are consecutive sensordata entries.

:class:`Movers` holds what the compiled loop needs: the motion table, the geometry at t = 0, each
obstacle's mocap id (−1: fixed), and the controller's obstacle arrays, written from the MuJoCo state
(``mocap_pos``, ``mocap_quat``) at every step, with the known velocities beside them.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import mujoco
import numpy as np
from numba import njit

from mm_mujoco.lbcs.motion import SPEC_SIZE, MotionTable, _dldt_kernel, reference_point
from mm_mujoco.robot_models.moving import CANCEL_EPS, cancel_term
from mm_mujoco.scenario import Scenario

__all__ = [
    "Movers",
    "body_name",
    "contact_sensor_name",
    "movers",
    "moving_bodies",
    "obstacle_arrays",
    "place_obstacles",
]


def body_name(kind: str, i: int) -> str:
    """The mocap body of moving obstacle i of ``kind`` (``ellipse`` or ``rod``)."""
    return f"moving_{kind}{i}"


def contact_sensor_name(body: str) -> str:
    """The contact sensor counting the robot's contacts with the moving body ``body``."""
    return f"robot_contacts_{body}"


def moving_bodies(scenario: Scenario) -> list[tuple[str, int]]:
    """(kind, index) of every moving obstacle, ellipses first (the motion table's order)."""
    out = [("ellipse", i) for i, m in enumerate(scenario.ellipse_motion) if m is not None]
    return out + [("rod", k) for k, m in enumerate(scenario.rod_motion) if m is not None]


class Movers(NamedTuple):
    """The moving obstacles of a compiled model (ellipses first, then rods; module doc)."""

    kind: np.ndarray  # motion table (lbcs.motion.MotionTable)
    spec: np.ndarray
    verts: np.ndarray
    count: np.ndarray  # type: ignore[assignment]  # a field, shadowing tuple.count
    spin: np.ndarray
    ref0: np.ndarray
    ell_center0: np.ndarray  # geometry at t = 0
    ell_angle0: np.ndarray
    rod_start0: np.ndarray
    rod_end0: np.ndarray
    moving: np.ndarray  # (N,) int: obstacle rows that move
    mocap: np.ndarray  # (N,) int: mocap id of each row in ``moving``
    rod_z: float  # [m] height of the rods' axes (the arm plane)
    # the controller's obstacle arrays (shared with its kernel arguments), from the MuJoCo state
    ell_center: np.ndarray
    ell_rotation: np.ndarray
    rod_start: np.ndarray
    rod_end: np.ndarray
    # the known velocities at the time the mocap bodies were last placed
    ell_velocity: np.ndarray
    ell_spin: np.ndarray
    rod_velocity: np.ndarray
    # obstacles.compensation: cancel, and what its ∂L/∂t reads of the controller's parameters
    cancel: bool
    lengths: np.ndarray
    radii: np.ndarray
    ell_axes: np.ndarray
    gamma: np.ndarray
    sigma: np.ndarray


def obstacle_arrays(scenario: Scenario) -> dict[str, np.ndarray]:
    """Writable copies of the controller's obstacle arrays (the compiled loop writes them)."""
    p = scenario.params
    return {
        name: np.array(getattr(p, name)) for name in ("ell_center", "ell_rotation", "rod_start", "rod_end")
    }


def movers(model: mujoco.MjModel, scenario: Scenario, arrays: dict[str, np.ndarray]) -> Movers:
    """The :class:`Movers` of a compiled model; ``arrays`` from :func:`obstacle_arrays`."""
    q = scenario.ellipse_center.shape[0]
    z = scenario.rod_start.shape[0]
    bodies = moving_bodies(scenario)
    rows = [i if kind == "ellipse" else q + i for kind, i in bodies]
    mocap = [int(model.body_mocapid[model.body(body_name(kind, i)).id]) for kind, i in bodies]
    if scenario.motion is None:  # an empty table: nothing moves
        table = MotionTable(
            kind=np.zeros(0, np.int64),
            spec=np.zeros((0, SPEC_SIZE)),
            verts=np.zeros((0, 1, 2)),
            count=np.zeros(0, np.int64),
            spin=np.zeros(0),
            ref0=np.zeros((0, 2)),
        )
    else:
        table = scenario.motion
    ell_center0, ell_angle0, rod_start0, rod_end0 = (
        np.ascontiguousarray(g) for g in scenario.obstacle_geometry
    )
    p = scenario.params
    return Movers(
        **table._asdict(),
        ell_center0=ell_center0,
        ell_angle0=ell_angle0,
        rod_start0=rod_start0,
        rod_end0=rod_end0,
        moving=np.array(rows, dtype=np.int64),
        mocap=np.array(mocap, dtype=np.int64),
        rod_z=float(scenario.mujoco.height),
        **arrays,
        ell_velocity=np.zeros((q, 2)),
        ell_spin=np.zeros(q),
        rod_velocity=np.zeros((z, 2)),
        cancel=scenario.compensation == "cancel",
        lengths=np.array(p.lengths),
        radii=np.array(p.radii),
        ell_axes=np.array(p.ell_axes),
        gamma=np.array(p.gamma),
        sigma=np.array(p.sigma),
    )


@njit(cache=True)
def place(mv, t, mocap_pos, mocap_quat):
    """Put the mocap bodies where the schedule has them at time t; keep the known velocities."""
    q = mv.ell_center0.shape[0]
    for j in range(mv.moving.shape[0]):
        i = mv.moving[j]
        b = mv.mocap[j]
        x, y, vx, vy = reference_point(t, mv.kind[i], mv.spec[i], mv.verts[i], mv.count[i], mv.ref0[i])
        if i < q:
            mocap_pos[b, 0] = mv.ell_center0[i, 0] + (x - mv.ref0[i, 0])
            mocap_pos[b, 1] = mv.ell_center0[i, 1] + (y - mv.ref0[i, 1])
            mocap_pos[b, 2] = 0.0
            half = 0.5 * (mv.ell_angle0[i] + mv.spin[i] * t)
            mocap_quat[b, 0] = math.cos(half)
            mocap_quat[b, 1] = 0.0
            mocap_quat[b, 2] = 0.0
            mocap_quat[b, 3] = math.sin(half)
            mv.ell_velocity[i, 0] = vx
            mv.ell_velocity[i, 1] = vy
            mv.ell_spin[i] = mv.spin[i]
        else:
            k = i - q
            mocap_pos[b, 0] = x
            mocap_pos[b, 1] = y
            mocap_pos[b, 2] = mv.rod_z
            mv.rod_velocity[k, 0] = vx
            mv.rod_velocity[k, 1] = vy


@njit(cache=True)
def read_obstacles(mv, mocap_pos, mocap_quat):
    """The controller's obstacle arrays from the mocap bodies' poses (the MuJoCo state)."""
    q = mv.ell_center0.shape[0]
    for j in range(mv.moving.shape[0]):
        i = mv.moving[j]
        b = mv.mocap[j]
        if i < q:
            mv.ell_center[i, 0] = mocap_pos[b, 0]
            mv.ell_center[i, 1] = mocap_pos[b, 1]
            w = mocap_quat[b, 0]
            s = mocap_quat[b, 3]
            norm = w * w + s * s
            mv.ell_rotation[i, 0] = (w * w - s * s) / norm  # cos ψ, sin ψ of the yaw quaternion
            mv.ell_rotation[i, 1] = 2.0 * w * s / norm
        else:
            k = i - q
            for a in range(2):
                mid = 0.5 * (mv.rod_start0[k, a] + mv.rod_end0[k, a])
                mv.rod_start[k, a] = mocap_pos[b, a] + (mv.rod_start0[k, a] - mid)
                mv.rod_end[k, a] = mocap_pos[b, a] + (mv.rod_end0[k, a] - mid)


@njit(cache=True)
def cancelling(mv, state, g, target, n3, n_nu):
    """Δu of ``obstacles.compensation: cancel`` at ``state`` (g of the controller there): the
    obstacles where the MuJoCo state has them, moving as their schedule says."""
    dldt = _dldt_kernel(
        state,
        mv.lengths,
        mv.radii,
        target,
        mv.ell_center,
        mv.ell_axes,
        mv.ell_rotation,
        mv.gamma,
        mv.ell_velocity,
        mv.ell_spin,
        mv.rod_start,
        mv.rod_end,
        mv.sigma,
        mv.rod_velocity,
    )
    return cancel_term(state[n3 : n3 + n_nu], g, dldt, CANCEL_EPS)


def place_obstacles(model: mujoco.MjModel, data: mujoco.MjData, scenario: Scenario, t: float) -> None:
    """Put the scenario's moving obstacles (mocap bodies) where its schedule has them at time t.

    Writes ``data.mocap_pos`` / ``data.mocap_quat`` only; call ``mujoco.mj_forward`` (or step) for
    the geoms to follow. A scenario with fixed obstacles only: nothing to do.
    """
    if not scenario.moving:
        return
    mv = movers(model, scenario, obstacle_arrays(scenario))
    place(mv, float(t), data.mocap_pos, data.mocap_quat)
