"""The NumPy twin of the two-link arm, part 4: the time integrators (docs/model.md §6).

The finite-difference Jacobian; the explicit (symplectic Euler), implicit trapezoidal (simplified
Newton) and adaptive integrators; the explicit scheme's stability limit.
"""
from __future__ import annotations

import math
from typing import Any, Callable, List, Optional, Tuple

import numpy as np

from ...errors import NumericalInstabilityError

from .model import (EPS, NEWTON_CONTRACTION, NEWTON_MAX_ITERATIONS, NEWTON_STALE_AFTER, SCALED_NEWTON, SQRT_EPS,
                    STABILITY_RTOL, STABILITY_TOL, Model)
from .plant import rhs


# =====================================================================================================
# 8. Jacobian and integrators (docs/model.md §6)
# =====================================================================================================
def finite_difference_jacobian(F: Callable[[np.ndarray], np.ndarray], y: np.ndarray,
                               F0: Optional[np.ndarray] = None) -> np.ndarray:
    """Dense forward-difference Jacobian; column i uses the step d_i = sqrt(eps) max(1, |y_i|)."""
    y = np.asarray(y, dtype=float)
    f0 = F(y) if F0 is None else F0
    n = y.size
    J = np.empty((f0.size, n))
    yp = y.copy()
    for i in range(n):
        d = SQRT_EPS * max(1.0, abs(float(y[i])))
        yp[i] = y[i] + d
        J[:, i] = (F(yp) - f0) / d
        yp[i] = y[i]
    return J


class ExplicitIntegrator:
    """Symplectic Euler: rates with the accelerations at y_n, then positions with the new rates;
    the first-order states (I, W) by forward Euler with their rates at y_n."""

    name = "explicit"

    def __init__(self, model: Model, dt: float) -> None:
        self.model = model
        self.dt = dt
        self.newton_iterations = 0
        self.jacobian_updates = 0
        self.max_newton_iterations = 0

    def invalidate(self) -> None:
        """The state was changed from outside (nothing is cached)."""

    def invalidate_rhs(self) -> None:
        """Nothing cached: nothing to drop."""

    def step(self, y: np.ndarray, time: float, step: int) -> None:
        """Advance ``y`` (in place) by one step."""
        npos, dt = self.model.npos, self.dt
        F = rhs(self.model, y, time)
        y[npos:2 * npos] += dt * F[npos:2 * npos]      # rates_{n+1} = rates_n + dt acc(y_n)
        y[:npos] += dt * y[npos:2 * npos]              # positions_{n+1} = positions_n + dt rates_{n+1}
        y[2 * npos:] += dt * F[2 * npos:]              # I, W: forward Euler


class TrapezoidalIntegrator:
    """Implicit trapezoidal rule y_{n+1} = y_n + dt/2 (F(y_n) + F(y_{n+1})) solved by a simplified Newton.

    The iteration matrix A = I - dt/2 J (J a finite-difference Jacobian) is factorised (here: inverted)
    once and kept across steps; it is refreshed at y_n when the Newton iteration fails with a Jacobian
    that was not evaluated at y_n in this step, and at the start of the next step after a convergence
    that took more than 2 iterations.  The predictor is one linearly implicit Euler step,
    y_n + A^-1 dt F_n.  The iteration stops when the estimated remaining error eta |delta|, with
    eta = theta/(1 - theta) from the observed contraction theta (the previous step's eta^0.8 on the
    first iteration), is below tol (1 + |y|); it fails when theta >= 0.9.  F(y_{n+1}) is cached as the
    next step's F_n.  ``scaled`` (time.newton = "scaled", as the core): once two steps since the last
    change of F from outside give the local error estimate est = dt/12 |F_{n+1} - 2 F_n + F_{n-1}|, the
    test is eta |delta_i| <= max(tol (1 + |y|), SCALED_NEWTON est_i) for every component i.
    """

    name = "trapezoidal"

    def __init__(self, model: Model, dt: float, tol: float, scaled: bool = False) -> None:
        self.model = model
        self.dt = dt
        self.tol = tol
        self.scaled = scaled
        self._history = 0                  # steps of F history since F last changed from outside
        self._F_prev: Optional[np.ndarray] = None
        self._F_prev2: Optional[np.ndarray] = None
        self._est: Optional[np.ndarray] = None
        self._F_end: Optional[np.ndarray] = None   # F and y at the end of the last step
        self._y_end: Optional[np.ndarray] = None
        self.newton_iterations = 0
        self.jacobian_updates = 0
        self.max_newton_iterations = 0
        self._A_inv: Optional[np.ndarray] = None
        self._stale = True                 # the first step evaluates J at y_0
        self._F_n: Optional[np.ndarray] = None
        self._y_of_F_n: Optional[np.ndarray] = None
        self._eta = 1.0                    # Newton contraction estimate theta/(1-theta), across steps

    def invalidate(self) -> None:
        """The state was changed from outside: drop the cached F_n and refresh J at the next step."""
        self._F_n = None
        self._y_of_F_n = None
        self._stale = True

    def invalidate_rhs(self) -> None:
        """Drop the cached F_n only (the core's TrapezoidalIntegrator::invalidate): after a step that ended at
        a disturbance's jump, whose end F was the left limit's."""
        self._F_n = None
        self._y_of_F_n = None

    def _F(self, y: np.ndarray, t: float) -> np.ndarray:
        return rhs(self.model, y, t)

    def _update_jacobian(self, y_n: np.ndarray, F_n: np.ndarray, t: float) -> None:
        J = finite_difference_jacobian(lambda v: self._F(v, t), y_n, F_n)
        A = np.eye(y_n.size) - 0.5 * self.dt * J
        self._A_inv = np.linalg.inv(A)
        self._stale = False
        self.jacobian_updates += 1

    def step(self, y: np.ndarray, time: float, step: int) -> None:
        """Advance ``y`` (in place) by one step; raises NumericalInstabilityError if Newton fails."""
        dt, tol = self.dt, self.tol
        y_n = y.copy()
        if self._F_n is None or self._y_of_F_n is None or not np.array_equal(self._y_of_F_n, y_n):
            self._F_n = self._F(y_n, time)  # the state was written from outside since the last step
            # the F history continues only if F here is what the last step left (as the core)
            if not (self._history > 0 and self._F_end is not None and self._y_end is not None
                    and np.array_equal(self._y_end, y_n)
                    and np.array_equal(self._F_end, self._F_n)):
                self._history = 0
        F_n = self._F_n
        fresh = False                      # J evaluated at y_n in this step?
        if self._stale or self._A_inv is None:
            self._update_jacobian(y_n, F_n, time)
            fresh = True
        iterations = 0
        while True:
            # predictor: one linearly implicit Euler step = the first simplified-Newton iterate from
            # y_n, whose residual -dt F_n is known (a solve, no evaluation of F)
            assert self._A_inv is not None
            yk = y_n + self._A_inv @ (dt * F_n)
            eta = max(self._eta, EPS) ** 0.8   # contraction estimate carried over from the last step
            converged = False
            previous = math.inf
            k = 0
            norm = math.inf
            for k in range(1, NEWTON_MAX_ITERATIONS + 1):
                G = yk - y_n - 0.5 * dt * (F_n + self._F(yk, time + dt))
                delta = -(self._A_inv @ G)
                yk += delta
                iterations += 1
                norm = float(np.abs(delta).max())
                floor = tol * (1.0 + float(np.abs(yk).max()))
                scaled = norm / floor
                if not math.isfinite(scaled):
                    break
                test = scaled
                if self._history >= 2:     # each component against its share of its local error
                    assert self._est is not None
                    test = float(np.max(np.abs(delta) / np.maximum(floor, SCALED_NEWTON * self._est)))
                if k >= 2:
                    theta = scaled / previous
                    if theta >= NEWTON_CONTRACTION:
                        break
                    eta = theta / (1.0 - theta)
                if eta * test <= 1.0:       # estimated remaining error eta |delta| <= tol (1 + |y|)
                    converged = True
                    self._eta = eta
                    break
                previous = scaled
            if converged:
                break
            if not fresh:
                self._update_jacobian(y_n, F_n, time)
                fresh = True
                continue
            self.newton_iterations += iterations
            self.max_newton_iterations = max(self.max_newton_iterations, iterations)
            raise NumericalInstabilityError(
                f"Newton iteration did not converge in the step from t = {time:.6g} s (step {step}): "
                f"last correction |delta| = {norm:.3g} after {k} iterations with a fresh Jacobian; "
                f"hint: reduce time.dt", time=time, step=step, component="newton", value=norm)
        self.newton_iterations += iterations
        self.max_newton_iterations = max(self.max_newton_iterations, iterations)
        if k > NEWTON_STALE_AFTER:
            self._stale = True
        y[:] = yk
        if self.scaled:
            self._F_prev2, self._F_prev = self._F_prev, F_n
        self._F_n = self._F(y, time + dt)  # F_{n+1}, the next step's F_n
        if self.scaled:
            self._F_end, self._y_end = self._F_n, y.copy()
            self._history += 1
            if self._history >= 2:
                assert self._F_prev is not None and self._F_prev2 is not None
                self._est = (dt / 12.0) * np.abs(self._F_n - 2.0 * self._F_prev + self._F_prev2)
        self._y_of_F_n = y.copy()


class ErrorControlled:
    """What the error-controlled twins share (the core's ErrorControlledIntegrator): tolerances (scalar
    and per component), the step proposal, the clock of the last accepted step, the step history,
    the counters, the step toward an end time and the smallest-step test."""

    name = ""

    def __init__(self, model: Model, dt: float, rtol: float, atol: float, max_step: float,
                 rtol_of: Optional[np.ndarray] = None, atol_of: Optional[np.ndarray] = None) -> None:
        self.model = model
        self.dt = dt
        self.rtol, self.atol = float(rtol), float(atol)
        # per component (time.rtol_blocks, time.atol_blocks), or the scalars; Newton's kappa: the scalar rtol
        self.rtol_v: Any = self.rtol if rtol_of is None else np.asarray(rtol_of, dtype=float)
        self.atol_v: Any = self.atol if atol_of is None else np.asarray(atol_of, dtype=float)
        self.max_step = float(max_step) if max_step > 0 else math.inf
        self.kappa = max(10.0 * EPS / self.rtol, min(0.03, math.sqrt(self.rtol)))
        self.h = float(dt)                 # the proposed next step
        self.t = 0.0
        self.t_prev = 0.0
        self.step_ends: List[float] = []
        self.step_sizes: List[float] = []
        self.newton_iterations = 0
        self.jacobian_updates = 0
        self.factorizations = 0
        self.max_newton_iterations = 0
        self.retries = 0
        self.accepted = 0
        self.rejected = 0

    def invalidate(self) -> None:
        """Nothing cached: every advance evaluates F at its start."""

    def _F(self, y: np.ndarray, t: float) -> np.ndarray:
        return rhs(self.model, y, t)

    def _next_step(self, t_end: float) -> Tuple[float, bool, bool]:
        """(h, last, shortened): the proposal within max_step, the rest of the way if it reaches, half the
        rest if it would leave a sliver."""
        remaining = t_end - self.t
        h = min(self.h, self.max_step)
        last = False
        if h >= remaining * (1.0 - 1e-12):
            h, last = remaining, True
        elif h > 0.5 * remaining:
            h = 0.5 * remaining
        return h, last, h < min(self.h, self.max_step)

    def _check_step_size(self, why: str) -> None:
        if self.h < max(1e-12, 64.0 * EPS * abs(self.t)):
            raise NumericalInstabilityError(
                f"the adaptive step size fell to {self.h:g} s at t = {self.t:.6g} s: {why}; "
                f"check the gains, or loosen time.rtol / time.atol",
                time=self.t, step=-1, component="step_size", value=self.h)

    def advance(self, y: np.ndarray, t: float, t_end: float,
                on_step: Optional[Callable[[float, float], bool]] = None) -> bool:
        """Advance y (in place) from t to exactly t_end; ``on_step(t0, t1)`` after each accepted step
        (returning False stops).  Raises NumericalInstabilityError when the step size underflows.  (Each
        scheme implements it; its docstring is this one.)"""
        raise NotImplementedError

    def step(self, y: np.ndarray, time: float, step: int) -> None:
        """One grid interval [time, time + dt] by as many accepted steps as the error control needs."""
        self.advance(y, time, time + self.dt)


class AdaptiveIntegrator(ErrorControlled):
    """TR-BDF2 with error control, the twin of the core's AdaptiveIntegrator (docs/model.md §6).

    As a stiffly accurate ESDIRK with d = 1 - √2/2 and w = √2/4: c = (0, 2d, 1),
    A = [[0, 0, 0], [d, d, 0], [w, w, d]], b = (w, w, d); the third-order bhat = ((1 - w)/3,
    (3w + 1)/3, d/3) gives the error estimate h Σ (b - bhat)_i k_i, filtered through (I - d h J)^-1
    and measured in the weighted RMS norm with weights 1/(atol + rtol max(|y_n|, |y_n+1|)); a step is
    accepted when it is at most 1.  Each implicit stage is solved by a simplified Newton iteration
    with A = I - d h J, converged when the estimated remaining error eta |dz| (eta = theta/(1 - theta))
    is below kappa = max(10 eps/rtol, min(0.03, sqrt(rtol))) in the norm with the step's starting
    weights.  J is kept across steps and refreshed (at the step's start, with F evaluated afresh) when
    an iteration contracts slowly (theta > 0.5 or more than 3 iterations) or fails with an older J;
    a failure with a fresh J quarters the step.  The next step size is PI-controlled,
    h (0.9 err^(-0.7/3) err_prev^(0.4/3)) within [0.2, 5], never growing after a rejection, kept
    when the factor lies in [0.8, 1.2] (so A need not be factorised again).  Dense output is the cubic
    Hermite interpolant of the step's end values and slopes.
    """

    name = "adaptive"
    D = 1.0 - math.sqrt(2.0) / 2.0
    W = math.sqrt(2.0) / 4.0
    B = (W, W, D)
    B_HAT = ((1.0 - W) / 3.0, (3.0 * W + 1.0) / 3.0, D / 3.0)
    ORDER = 3.0

    def __init__(self, model: Model, dt: float, rtol: float, atol: float, max_step: float,
                 rtol_of: Optional[np.ndarray] = None, atol_of: Optional[np.ndarray] = None) -> None:
        super().__init__(model, dt, rtol, atol, max_step, rtol_of, atol_of)
        self.err_prev = 1e-4
        self.eta = 1.0
        self.rejected_last = False
        self.fresh_j = False
        self.stale_j = True
        self._J: Optional[np.ndarray] = None
        self._A_inv: Optional[np.ndarray] = None
        self._c: Optional[float] = None
        self._ends: Optional[Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = None

    def _refresh_jacobian(self, y: np.ndarray, t: float) -> None:
        f = self._F(y, t)
        self._J = finite_difference_jacobian(lambda v: self._F(v, t), y, f)
        self._A_inv = None
        self.jacobian_updates += 1
        self.fresh_j, self.stale_j = True, False
        self.eta = 1.0

    def _factor(self, h: float) -> None:
        c = self.D * h
        if self._A_inv is not None and self._c == c:
            return
        assert self._J is not None
        self.factorizations += 1
        self.eta = 1.0
        self._A_inv = np.linalg.inv(np.eye(self._J.shape[0]) - c * self._J)
        self._c = c

    def _wrms(self, v: np.ndarray, w: np.ndarray) -> float:
        return float(np.sqrt(np.mean((v * w) ** 2)))

    def _stage(self, t: float, h: float, base: np.ndarray, z: np.ndarray, w: np.ndarray) -> bool:
        eta = max(self.eta, EPS) ** 0.8
        prev = 0.0
        dh = self.D * h
        assert self._A_inv is not None
        for k in range(1, NEWTON_MAX_ITERATIONS + 1):
            g = z - base - dh * self._F(z, t)
            delta = self._A_inv @ g
            z -= delta
            self.newton_iterations += 1
            dn = self._wrms(delta, w) / self.kappa
            if not math.isfinite(dn):
                return False
            if k >= 2:
                theta = dn / prev
                if theta >= NEWTON_CONTRACTION:
                    return False
                if theta > 0.5:
                    self.stale_j = True
                eta = theta / (1.0 - theta)
            if eta * dn <= 1.0:
                self.eta = eta
                self.max_newton_iterations = max(self.max_newton_iterations, k)
                if k > 3:
                    self.stale_j = True
                return True
            prev = dn
        return False

    def _attempt(self, y: np.ndarray, t: float, h: float, k1: np.ndarray):
        """One step from (t, y): (status, err, y_new, k3) with status 'accepted', 'rejected' or 'newton'."""
        self._factor(h)
        w = 1.0 / (self.atol_v + self.rtol_v * np.abs(y))
        dh = self.D * h
        base = y + dh * k1
        z = base + dh * k1
        if not self._stage(t + 2.0 * dh, h, base, z, w):
            return "newton", math.nan, None, None
        k2 = (z - base) / dh
        base = y + (self.W * h) * (k1 + k2)
        z = base + dh * k2
        if not self._stage(t + h, h, base, z, w):
            return "newton", math.nan, None, None
        k3 = (z - base) / dh
        e = [b - bh for b, bh in zip(self.B, self.B_HAT)]
        est = h * (e[0] * k1 + e[1] * k2 + e[2] * k3)
        assert self._A_inv is not None
        filt = self._A_inv @ est
        w = 1.0 / (self.atol_v + self.rtol_v * np.maximum(np.abs(y), np.abs(z)))
        err = self._wrms(filt, w)
        return ("accepted" if err <= 1.0 else "rejected"), err, z, k3

    def advance(self, y: np.ndarray, t: float, t_end: float,
                on_step: Optional[Callable[[float, float], bool]] = None) -> bool:
        self.t = t
        if not t_end > t:
            return True
        k1 = self._F(y, t)
        if self._J is None or self.stale_j:
            self._refresh_jacobian(y, t)
        else:
            self.fresh_j = False
        while self.t < t_end:
            if self.stale_j:
                self._refresh_jacobian(y, self.t)
            h, last, shortened = self._next_step(t_end)
            status, err, y_new, k3 = self._attempt(y, self.t, h, k1)
            if status != "accepted":
                self.rejected += 1
                if status == "newton" and not self.fresh_j:
                    self.retries += 1
                    self._refresh_jacobian(y, self.t)
                    continue
                fac = 0.25 if status == "newton" or not math.isfinite(err) else \
                    max(0.2, 0.9 * err ** (-1.0 / self.ORDER))
                self.h = h * min(fac, 0.9)
                self.rejected_last = True
                self._check_step_size("the Newton iteration does not converge" if status == "newton"
                                      else f"the error test cannot be met (error norm {err:g})")
                continue
            assert y_new is not None and k3 is not None
            self.accepted += 1
            self._ends = (y.copy(), k1, y_new.copy(), k3)
            y[:] = y_new
            k1 = k3
            self.t_prev = self.t
            self.t = t_end if last else self.t + h
            self.step_ends.append(self.t)
            self.step_sizes.append(h)
            e = max(err, 1e-10)
            fac = 0.9 * e ** (-0.7 / self.ORDER) * self.err_prev ** (0.4 / self.ORDER)
            fac = min(5.0, max(0.2, fac))
            if self.rejected_last:
                fac = min(fac, 1.0)
            hn = h * fac
            if 0.8 * h <= hn <= 1.2 * h:
                hn = h
            self.h = max(hn, self.h) if shortened else hn
            self.err_prev = max(err, 1e-4)
            self.rejected_last = False
            self.fresh_j = False
            if on_step is not None and on_step(self.t_prev, self.t) is False:
                return False
        return True

    def interpolate(self, tq: float) -> np.ndarray:
        """The dense output at tq in the last accepted step (cubic Hermite)."""
        assert self._ends is not None
        y0, f0, y1, f1 = self._ends
        h = self.t - self.t_prev
        s = (tq - self.t_prev) / h if h > 0 else 1.0
        h00, h10 = (1 + 2 * s) * (1 - s) ** 2, s * (1 - s) ** 2
        h01, h11 = s * s * (3 - 2 * s), s * s * (s - 1)
        return h00 * y0 + h10 * h * f0 + h01 * y1 + h11 * h * f1


# =====================================================================================================
# 9. Explicit stability limit (docs/model.md §6)
# =====================================================================================================
def amplification_matrix(model: Model, J0: np.ndarray, dt: float) -> np.ndarray:
    """One-step amplification matrix M(dt) of the explicit scheme linearised with J0 = dF/dy.

    With q = positions, v = rates, z = (I, W) and the blocks a_q a_v a_z (acceleration rows) and
    c_q c_v c_z (z rows):
        M = [[I + dt² a_q, dt I + dt² a_v, dt² a_z],
             [dt a_q,      I + dt a_v,     dt a_z ],
             [dt c_q,      dt c_v,         I + dt c_z]]
    """
    npos, n = model.npos, model.n_state
    q, v, z = slice(0, npos), slice(npos, 2 * npos), slice(2 * npos, n)
    a_q, a_v, a_z = J0[v, q], J0[v, v], J0[v, z]
    c_q, c_v, c_z = J0[z, q], J0[z, v], J0[z, z]
    Ip, Iz = np.eye(npos), np.eye(n - 2 * npos)
    M = np.empty((n, n))
    M[q, q] = Ip + dt * dt * a_q
    M[q, v] = dt * Ip + dt * dt * a_v
    M[q, z] = dt * dt * a_z
    M[v, q] = dt * a_q
    M[v, v] = Ip + dt * a_v
    M[v, z] = dt * a_z
    M[z, q] = dt * c_q
    M[z, v] = dt * c_v
    M[z, z] = Iz + dt * c_z
    return M


def spectral_radius(model: Model, J0: np.ndarray, dt: float) -> float:
    """rho(M(dt)) by numpy.linalg.eigvals."""
    return float(np.max(np.abs(np.linalg.eigvals(amplification_matrix(model, J0, dt)))))


def explicit_stable(model: Model, J0: np.ndarray, dt: float) -> bool:
    """Is dt stable for the explicit scheme: rho(M(dt)) <= (1 + 1e-4) exp(g dt), with g as in
    :func:`explicit_stability_limit`?  One eigenvalue problem when rho <= 1 + 1e-4 (enough whatever
    g >= 0), one more for g otherwise."""
    r = math.log(spectral_radius(model, J0, dt))
    if r <= math.log1p(STABILITY_TOL):
        return True
    growth = max(0.0, float(np.max(np.linalg.eigvals(J0).real)))
    return r <= math.log1p(STABILITY_TOL) + growth * dt


def explicit_stability_limit(model: Model, J0: np.ndarray) -> float:
    """Largest dt with rho(M(dt)) <= (1 + 1e-4) exp(g dt): bracket by doubling or halving from
    2 / max|eig(J0)|, then bisect to a relative width of 1e-6.  g = max(0, max Re eig(J0)) is the linearisation's own growth rate
    (zero for the controlled cases; positive, e.g., for rotary tips under "pd"), so the test asks that
    the scheme not amplify faster than the dynamics do.  Returns 0.0 below 1e-12 s and inf beyond 1e6 s."""
    growth = max(0.0, float(np.max(np.linalg.eigvals(J0).real)))   # an unstable linearisation may grow

    def stable(dt: float) -> bool:
        return math.log(spectral_radius(model, J0, dt)) <= math.log1p(STABILITY_TOL) + growth * dt

    # bracket around 2 / max|eig(J0)| (the limit of an undamped oscillator), then bisect
    eig = np.linalg.eigvals(J0)
    fastest = float(np.max(np.abs(eig)))
    guess = 2.0 / fastest if fastest > 0 else 1.0
    if stable(guess):
        lo, hi = guess, 2.0 * guess
        while stable(hi):
            lo, hi = hi, 2.0 * hi
            if hi > 1e6:               # stable for every step size tried
                return math.inf
    else:
        lo, hi = 0.5 * guess, guess
        while not stable(lo):
            lo, hi = 0.5 * lo, lo
            if lo < 1e-12:
                return 0.0
    while hi - lo > STABILITY_RTOL * lo:
        mid = 0.5 * (lo + hi)
        if stable(mid):
            lo = mid
        else:
            hi = mid
    return lo


