"""Root tracking of the forward-kinematics branch (thesis Sec. 3.1.2, Method 3: Newton-Raphson).

Given the actuated coordinates, the dependent coordinates y solve eta(y) = 0; starting from the previous
instant's solution, Newton's method stays on the branch being tracked.
"""

from __future__ import annotations

import numpy as np

from ..errors import KinematicsError, SingularityError
from ..numerics import COND_LIMIT, condition_number
ILL_CONDITIONED = 1e4   # failing to converge with a condition number above this is reported as a singularity
# (a regular SRSPM pose has condition numbers of about 1e2; Newton stalls near a singular pose long before 1e12)


def newton(residual, y0, *, tol=1e-13, max_iter=25, cond_limit=COND_LIMIT, context=""):
    """Solve residual(y) = (eta, J_eta) -> eta = 0 by Newton-Raphson from y0.

    Stops when max|eta| <= tol (the thesis's numerical zero) or when the update is below 1e-15 relative.
    Returns (y, iterations, max|eta|). Raises SingularityError when J_eta is ill-conditioned (condition
    number > cond_limit, with its determinant) and KinematicsError when it does not converge.
    """
    y = np.array(y0, dtype=float)
    for it in range(max_iter + 1):
        eta, J = residual(y)
        err = float(np.max(np.abs(eta))) if eta.size else 0.0
        if not np.isfinite(err):
            raise KinematicsError(f"Newton-Raphson root tracking diverged{context} (residual {err})")
        try:
            Jinv = np.linalg.inv(J)
        except np.linalg.LinAlgError:
            raise SingularityError(f"constraint Jacobian is exactly singular{context}", matrix="J_eta",
                                   cond=np.inf, det=0.0) from None
        cond = condition_number(J, Jinv)
        if cond > cond_limit:
            det = float(np.linalg.det(J))
            raise SingularityError(f"constraint Jacobian is singular{context}: condition number {cond:.3g} > "
                                   f"{cond_limit:.1g}, det = {det:.3g}", matrix="J_eta", cond=float(cond), det=det)
        if err <= tol:
            return y, it, err
        step = Jinv @ eta
        y -= step
        if np.max(np.abs(step)) <= 1e-15 * max(1.0, np.max(np.abs(y))):
            eta, _ = residual(y)
            return y, it + 1, float(np.max(np.abs(eta)))
    cond = condition_number(J)
    det = float(np.linalg.det(J))
    msg = (f"Newton-Raphson root tracking did not converge in {max_iter} iterations{context} "
           f"(max|eta| = {err:.3g} > {tol:.1g}); the constraint Jacobian has condition number {cond:.3g}, "
           f"det = {det:.3g}")
    if cond > ILL_CONDITIONED:
        raise SingularityError(msg + " -- the mechanism is at or near a singular configuration",
                               matrix="J_eta", cond=cond, det=det)
    raise KinematicsError(msg)
