"""Simulation results: per-cell trajectories, statuses and work statistics."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np


class Status(enum.IntEnum):
    """How a cell's run ended: the one list of statuses, for the compiled driver (as the
    integer constants ``S_*``), results (``Result.status``), files and docs.

    ``NOT_RUN`` is the value of a cell before it is integrated; no run ends with it (the
    compiled driver and the scipy backend end every cell with one of the others, each of which
    ``tests/test_statuses.py`` and ``tests/test_tracker_input.py`` produce), so status counts
    list it at 0."""

    NOT_RUN = 0
    DONE = 1
    OUTSIDE = 2
    MAX_STEPS = 3
    STEP_UNDERFLOW = 4
    NONFINITE = 5
    DEPOSITED = 6
    EXITED = 7

    @property
    def label(self) -> str:
        """The name results and files use (``"done"``, ``"not run"``, ...)."""
        return "not run" if self is Status.NOT_RUN else self.name.lower()

    @property
    def advice(self) -> str:
        return _ADVICE.get(self, "")


_ADVICE = {
    Status.DONE: "reached t_end",
    Status.OUTSIDE: "the cell's centre left the flow domain, not through a port (out of "
    "domain); see t_final and final_position",
    Status.MAX_STEPS: "hit max_steps: raise max_steps, loosen rtol, or use a stiff integrator "
    "(rodas4)",
    Status.STEP_UNDERFLOW: "the step size underflowed: the problem is too stiff for this "
    "method; use rodas4",
    Status.NONFINITE: "the state became non-finite: the step is beyond the method's stability "
    "limit",
    Status.DEPOSITED: "deposited (trapped): in wall contact and slower than the Deposition "
    "rule for its duration; see final_position",
    Status.EXITED: "left through a port of the device: see exit_port (the port's name) and t_final",
}
STATUS_NAMES = {int(s): s.label for s in Status}
STATUS_ADVICE = {int(s): s.advice for s in Status if s.advice}
# plain integers for compiled code
S_DONE, S_OUTSIDE, S_MAX_STEPS = int(Status.DONE), int(Status.OUTSIDE), int(Status.MAX_STEPS)
S_UNDERFLOW, S_NONFINITE = int(Status.STEP_UNDERFLOW), int(Status.NONFINITE)
S_DEPOSITED, S_EXITED = int(Status.DEPOSITED), int(Status.EXITED)
CONTACT_NAMES = ("moving", "lying", "standing")


@dataclass
class Result:
    """Trajectories of ``N`` cells saved at ``len(t)`` times (SI units).

    Attributes
    ----------
    t : (T,) array
        Save times (s).
    position, velocity, orientation : (N, T, 3) arrays
        Centre (m), velocity (m/s), unit symmetry axis (global frame). NaN after a cell stops.
    quaternion : (N, T, 4) array
        ``(eps1, eps2, eps3, eta)``.
    angular_velocity : (N, T, 3) array
        Body-frame angular velocity (1/s).
    status : (N,) int array
        See :data:`STATUS_NAMES`; ``status_names`` gives them as strings.
    t_final : (N,) array
        Time each cell reached.
    final_position, final_orientation : (N, 3) arrays
        State at ``t_final`` (for a cell that left the domain: its last point inside).
    contact : (N, T) int8 array
        Contact mode over the interval ending at each save: 0 moving (no wall contact), 1
        lying, 2 standing (the strongest seen; :data:`CONTACT_NAMES`).
    exit_port : list
        Per cell, the name of the port it left through (status ``exited``), else None.
    stats : dict
        ``accepted``, ``rejected``, ``rhs_evals``, ``jacobians`` (totals and per cell),
        ``wall_time`` (s).
    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    orientation: np.ndarray
    quaternion: np.ndarray
    angular_velocity: np.ndarray
    status: np.ndarray
    t_final: np.ndarray
    stats: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    final_position: np.ndarray | None = None
    final_orientation: np.ndarray | None = None
    contact: np.ndarray | None = None
    exit_port: list | None = None

    @property
    def n_cells(self) -> int:
        return self.position.shape[0]

    @property
    def status_names(self) -> list[str]:
        return [STATUS_NAMES[int(s)] for s in self.status]

    @property
    def in_contact(self) -> np.ndarray:
        """(N, T) bool: in wall contact (lying or standing) over the interval to each save."""
        return self.contact > 0

    @property
    def ok(self) -> bool:
        return bool(np.all(self.status == 1))

    def summary(self) -> str:
        vals, cnt = np.unique(self.status, return_counts=True)
        counts = {STATUS_NAMES[int(k)]: int(v) for k, v in zip(vals, cnt, strict=True)}
        s = self.stats
        lines = [
            f"{self.n_cells} cells: {counts}; {s.get('accepted', 0)} accepted / "
            f"{s.get('rejected', 0)} rejected steps, {s.get('rhs_evals', 0)} RHS "
            f"evaluations, {s.get('wall_time', 0.0):.3g} s"
        ]
        for k in sorted(set(int(v) for v in self.status) - {1}):
            lines.append(f"  {STATUS_NAMES[k]}: {STATUS_ADVICE.get(k, '')}")
        return "\n".join(lines)

    def __repr__(self):
        return f"Result({self.summary()})"
