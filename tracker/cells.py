"""Initial conditions of a set of cells of one shape."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flowfem.errors import ParameterError

from . import dynamics as dyn
from .quaternion import quat_from_orientation, quat_multiply
from .shape import CellShape


@dataclass(frozen=True)
class Cells:
    """``N`` cells of one :class:`CellShape`.

    Parameters
    ----------
    positions : (N, 3) array
        Centres (m).
    orientations : (N, 3) array
        Symmetry-axis directions (normalised here; zero length is refused).
    shape : CellShape
        Semi-axes and density.
    velocities : (N, 3) array, optional
        Initial velocities for the inertial model (default: the fluid velocity there, as in
        the paper). Initial angular velocities are zero (paper).
    flow_scale : (float, float), optional
        Flow speed (m/s) and velocity-gradient scale (1/s) that set the error norm's scales,
        the first step and the wall step cap (default: the largest at these cells, so a
        cell's trajectory depends on which cells share its batch; fix it, e.g. from a whole
        ensemble, to make trajectories independent of batching).
    spins : (N,) array, optional
        Initial rotation (rad) of each cell about its own symmetry axis (default 0). An
        axisymmetric cell's motion does not depend on it; with ``wall_shape="beads"`` its
        bead envelope does (a spin-invariance check).
    """

    positions: np.ndarray
    orientations: np.ndarray
    shape: CellShape
    velocities: np.ndarray | None = None
    flow_scale: tuple[float, float] | None = None
    spins: np.ndarray | None = None

    def __post_init__(self):
        x = np.array(self.positions, dtype=float, ndmin=2)
        p = np.array(self.orientations, dtype=float, ndmin=2)
        if x.ndim != 2 or x.shape[1] != 3:
            raise ParameterError("positions", f"shape {x.shape}", "an (N, 3) array in m")
        if p.shape != x.shape:
            raise ParameterError(
                "orientations", f"shape {p.shape}", f"the shape of positions {x.shape}"
            )
        if not np.all(np.isfinite(x)):
            raise ParameterError("positions", "non-finite values", "finite coordinates in m")
        nrm = np.linalg.norm(p, axis=1)
        if not np.all(np.isfinite(nrm)) or np.any(nrm < 1e-12):
            raise ParameterError(
                "orientations",
                "a zero-length or non-finite vector",
                "non-zero finite direction vectors",
            )
        if not isinstance(self.shape, CellShape):
            raise ParameterError("shape", type(self.shape).__name__, "a tracker.CellShape")
        object.__setattr__(self, "positions", x)
        object.__setattr__(self, "orientations", p / nrm[:, None])
        if self.velocities is not None:
            v = np.array(self.velocities, dtype=float, ndmin=2)
            if v.shape != x.shape or not np.all(np.isfinite(v)):
                raise ParameterError(
                    "velocities", f"shape {v.shape}", f"finite values of shape {x.shape}"
                )
            object.__setattr__(self, "velocities", v)
        if self.flow_scale is not None:
            sc = tuple(float(v) for v in np.ravel(self.flow_scale))
            if len(sc) != 2 or not all(np.isfinite(v) and v > 0 for v in sc):
                raise ParameterError(
                    "flow_scale", self.flow_scale, "(speed in m/s, rate in 1/s), both > 0"
                )
            object.__setattr__(self, "flow_scale", sc)
        if self.spins is not None:
            sp = np.array(self.spins, dtype=float, ndmin=1)
            if sp.shape != (x.shape[0],) or not np.all(np.isfinite(sp)):
                raise ParameterError(
                    "spins", f"shape {sp.shape}", f"({x.shape[0]},) finite angles in rad"
                )
            object.__setattr__(self, "spins", sp)

    @classmethod
    def single(cls, position, orientation, shape: CellShape | None = None) -> Cells:
        return cls(
            np.asarray(position, float)[None],
            np.asarray(orientation, float)[None],
            shape or CellShape(),
        )

    @property
    def n(self) -> int:
        return self.positions.shape[0]

    def quaternions(self) -> np.ndarray:
        q = np.atleast_2d(quat_from_orientation(self.orientations))
        if self.spins is None:
            return q
        # q (x) exp(spin e2 / 2): a rotation about the body's symmetry axis x2
        h = 0.5 * self.spins
        s = np.column_stack([np.zeros(self.n), np.sin(h), np.zeros(self.n), np.cos(h)])
        return quat_multiply(q, s)

    def initial_state(self, model: int, flow) -> np.ndarray:
        q = self.quaternions()
        if model == dyn.OVERDAMPED:
            return np.hstack([self.positions, q])
        if self.velocities is not None:
            u = self.velocities
        else:
            u = np.asarray(flow.velocity(self.positions), dtype=float)
            if not np.all(np.isfinite(u)):
                bad = int(np.argmax(~np.all(np.isfinite(u), axis=1)))
                raise ParameterError(
                    "cells.positions",
                    f"row {bad} outside the flow domain",
                    "positions inside the flow",
                )
        return np.hstack([u, self.positions, np.zeros((self.n, 3)), q])

    def flow_scales(self, flow) -> tuple[float, float]:
        """Largest flow speed (m/s) and velocity-gradient entry (1/s) at the cells, or
        ``flow_scale`` where given."""
        u = np.asarray(flow.velocity(self.positions), dtype=float)
        if not np.all(np.isfinite(u)):
            bad = int(np.argmax(~np.all(np.isfinite(u), axis=1)))
            raise ParameterError(
                "cells.positions", f"row {bad} outside the flow domain", "positions inside the flow"
            )
        if self.flow_scale is not None:
            return self.flow_scale
        G = np.asarray(flow.gradient(self.positions), dtype=float)
        return max(float(np.abs(u).max()), 1e-9), max(float(np.abs(G).max()), 1e-3)

    def scales(self, model: int, U: float, rate: float) -> np.ndarray:
        """Component scales for the error norm: a, flow speed U, shear rate, 1."""
        a = self.shape.a
        if model == dyn.OVERDAMPED:
            return np.array([a, a, a, 1.0, 1.0, 1.0, 1.0])
        return np.array([U, U, U, a, a, a, rate, rate, rate, 1.0, 1.0, 1.0, 1.0])

    def initial_step(self, model: int, U: float, rate: float, t_end: float) -> float:
        """A safe first step: a tenth of the fastest relaxation (inertial) or 1 % of the
        flow's time scales (overdamped); the controller adapts it at once."""
        if model == dyn.INERTIAL:
            tau = min(
                self.shape.translational_relaxation_times().min(),
                self.shape.rotational_relaxation_times().min(),
            )
            return min(0.1 * tau, t_end)
        return min(1e-2 / rate, 1e-2 * self.shape.a / U, 1e-2 * t_end)

    def seeds(self, seed) -> np.ndarray:
        """Per-cell seeds derived from one seed (or Generator): reproducible, independent.

        An integer ``ndarray`` of shape ``(N,)`` is taken as the per-cell seeds themselves
        (each in ``[0, 2**32)``), so that a cell's stream need not depend on its batch.
        """
        if isinstance(seed, np.ndarray) and seed.dtype.kind in "iu":
            s = seed.astype(np.int64)
            if s.shape != (self.n,) or np.any(s < 0) or np.any(s >= 2**32):
                raise ParameterError(
                    "seed",
                    f"an integer array of shape {seed.shape}",
                    f"shape ({self.n},) with values in [0, 2**32)",
                )
            return s
        if isinstance(seed, np.random.Generator):
            ss = np.random.SeedSequence(int(seed.integers(2**63 - 1)))
        else:
            try:
                ss = np.random.SeedSequence(seed)
            except (TypeError, ValueError):
                raise ParameterError(
                    "seed",
                    seed,
                    "None, a non-negative int (or a sequence of them), a numpy Generator, or "
                    f"an integer array of shape ({self.n},)",
                ) from None
        return np.array(
            [int(c.generate_state(1, np.uint32)[0]) for c in ss.spawn(self.n)], dtype=np.int64
        )
