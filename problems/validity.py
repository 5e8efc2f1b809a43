"""State validity by MuJoCo collision checking: the checker OMPL calls for every state.

A configuration is valid when it is inside the joint limits and the MuJoCo scene, posed at it, has
no contacts (``mj_kinematics`` + ``mj_collision``; what may touch what is set in the MJCF with
``contype``/``conaffinity`` and ``<exclude>``). The same checker serves the point problems (the
point is a small sphere on three slide joints) and the robot arms.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
import numpy.typing as npt

from learned_constraints.exceptions import DimensionMismatch, InvalidOption
from learned_constraints.validation import check_samples


class MujocoValidityChecker:
    """Collision and joint-limit test of configurations q in a MuJoCo model.

    Args:
        model: The compiled scene.
        qpos_indices: Where each of the d coordinates of q goes in ``qpos``, shape (d,);
            default: the first d entries.
        lower: Lowest allowed q, shape (d,); default: no limit.
        upper: Highest allowed q, shape (d,); default: no limit.

    Attributes:
        n_checks: How many configurations were checked so far.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        qpos_indices: Sequence[int] | None = None,
        lower: npt.ArrayLike | None = None,
        upper: npt.ArrayLike | None = None,
    ) -> None:
        if qpos_indices is None:
            qpos_indices = range(model.nq)
        self.qpos_indices = np.asarray(qpos_indices, dtype=np.int64)
        if self.qpos_indices.size == 0 or self.qpos_indices.max() >= model.nq or self.qpos_indices.min() < 0:
            raise InvalidOption(f"qpos_indices must lie in [0, {model.nq}); got {self.qpos_indices.tolist()}.")
        self.ambient_dim = int(self.qpos_indices.size)
        infinite = np.full(self.ambient_dim, np.inf)
        self.lower = -infinite if lower is None else np.asarray(lower, dtype=np.float64)
        self.upper = infinite if upper is None else np.asarray(upper, dtype=np.float64)
        if self.lower.shape != (self.ambient_dim,) or self.upper.shape != (self.ambient_dim,):
            raise DimensionMismatch(f"Joint limits must have shape ({self.ambient_dim},).")
        self.model = model
        self.data = mujoco.MjData(model)
        self._contiguous = bool(np.array_equal(self.qpos_indices, np.arange(self.ambient_dim)))
        self.n_checks = 0

    def is_valid(self, q: np.ndarray) -> bool:
        """q: configuration, shape (d,). True when finite, collision-free and within limits."""
        self.n_checks += 1
        # Written so that NaN fails too (every comparison with NaN is False); MuJoCo never sees it.
        if not ((q >= self.lower).all() and (q <= self.upper).all()):
            return False
        data = self.data
        if self._contiguous:
            data.qpos[: self.ambient_dim] = q
        else:
            data.qpos[self.qpos_indices] = q
        mujoco.mj_kinematics(self.model, data)
        mujoco.mj_collision(self.model, data)
        return data.ncon == 0

    def are_valid(self, Q: npt.ArrayLike) -> np.ndarray:
        """Q: configurations, shape (N, d) -> (N,) bool.

        The batched path: one vectorised joint-limit test, then a tight ``mj_kinematics`` +
        ``mj_collision`` loop over the rows inside the limits. On these small scenes it is faster
        than ``mujoco.batch`` (whose ``mjSTAGE_POS`` also runs inertia and constraint set-up;
        ``benchmarks/validity_speed.py`` measures both).
        """
        Q = check_samples(Q, ambient_dim=self.ambient_dim, name="configurations")
        self.n_checks += len(Q)
        valid = np.all((Q >= self.lower) & (Q <= self.upper), axis=1)
        model, data = self.model, self.data
        kinematics, collision = mujoco.mj_kinematics, mujoco.mj_collision
        qpos = data.qpos
        if self._contiguous:
            target = qpos[: self.ambient_dim]
            for row in np.flatnonzero(valid):
                target[:] = Q[row]
                kinematics(model, data)
                collision(model, data)
                valid[row] = data.ncon == 0
        else:
            for row in np.flatnonzero(valid):
                qpos[self.qpos_indices] = Q[row]
                kinematics(model, data)
                collision(model, data)
                valid[row] = data.ncon == 0
        return valid

    def __call__(self, state) -> bool:
        """OMPL's state validity callback: reads the state's d coordinates."""
        q = np.fromiter((state[i] for i in range(self.ambient_dim)), dtype=np.float64, count=self.ambient_dim)
        return bool(self.is_valid(q))
