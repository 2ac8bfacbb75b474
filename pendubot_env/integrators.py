"""Fixed-step integration of the Pendubot: classical RK4, torque held over the control period.

:func:`rk4_step` advances any states by one control period with the compiled RK4 of the env
(:func:`pendubot_env.batch.integrate`, from the single source of the equations,
:func:`pendubot_env.model.accel_core`); :func:`pendubot_env.reference.integrate` is the same
scheme in plain numpy.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pendubot_env.batch import integrate
from pendubot_env.config import TaskConfig
from pendubot_env.params import ExosystemParams, PendubotParams
from pendubot_env.validation import as_float_array, as_state, check_int, check_positive

__all__ = ["DEFAULT_SUBSTEPS", "rk4_step"]

#: Default number of RK4 substeps per control period. With ``dt = 0.01`` (substep 2.5 ms)
#: the error against a tight-tolerance DOP853 solution over 2 s from states near upright
#: stays below 1e-6 rad (``tests/test_integrators.py``).
DEFAULT_SUBSTEPS = 4


def rk4_step(
    x: ArrayLike,
    tau: ArrayLike,
    dt: float,
    params: PendubotParams,
    substeps: int = DEFAULT_SUBSTEPS,
) -> NDArray[np.float64]:
    """Advance the state by one control period ``dt`` with the torque held constant.

    Parameters
    ----------
    x : array_like, shape (4,) or (N, 4)
        State(s) ``(q1, q2, dq1, dq2)``.
    tau : float or array_like, shape () or (N,)
        Shoulder torque held over the period, N m (not saturated here).
    dt : float
        Control period, s (> 0).
    params : PendubotParams
    substeps : int
        Number of RK4 steps of size ``dt / substeps`` (>= 1).

    Returns
    -------
    ndarray, shape like ``x``
        The state at ``t + dt``. ``x`` is not modified.
    """
    x = as_state(x, "x")
    if x.ndim > 2:
        raise ValueError(f"x must have shape (4,) or (N, 4), got {x.shape}")
    dt = check_positive(dt, "dt")
    n = check_int(substeps, "substeps")
    if not isinstance(params, PendubotParams):
        raise TypeError(f"params must be a PendubotParams, got {type(params).__name__}")
    batch = np.ascontiguousarray(np.atleast_2d(x).T)  # (4, N)
    tau_arr = np.ascontiguousarray(
        np.broadcast_to(as_float_array(tau, "tau"), batch.shape[1:]), dtype=np.float64
    )
    rec = TaskConfig(dt=dt, substeps=n).kernel_record(params, ExosystemParams())
    return integrate(batch, tau_arr, rec).reshape(x.shape)
