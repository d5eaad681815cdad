"""The NumPy twin of the two-link arm, part 4b: the Radau IIA integrator (docs/model.md §6), beside the
fixed-step and TR-BDF2 integrators of integrators.py; the core's is cpp/src/integrators/radau.cpp."""
from __future__ import annotations

import math
from typing import Callable, Optional, Tuple

import numpy as np

from .integrators import ErrorControlled, finite_difference_jacobian
from .model import EPS, Model


class RadauIntegrator(ErrorControlled):
    """Radau IIA of order 5 with error control (docs/model.md §6), as the core's RadauIntegrator
    (cpp/src/integrators/radau.cpp), which follows Hairer & Wanner's RADAU5.

    The three collocation stages Z_i = Y_i - y (at c = (4 - sqrt 6)/10, (4 + sqrt 6)/10, 1) solve
    Z = h (A x I) F(y + Z) by a simplified Newton iteration on W = (T^-1 x I) Z, where
    T^-1 A^-1 T = [[gamma, 0, 0], [0, alpha, beta], [0, -beta, alpha]]: one real system with
    I - (h/gamma) J and one complex one with I - (h/mu) J, mu = alpha - i beta, per iteration.  The
    iteration stops when its estimated remaining error is below kappa in the error norm; a contraction
    rate that cannot get there within the iterations left shrinks h.  The local error estimate is that
    of the embedded third-order formula, (I - h/gamma J)^-1 (h/gamma) (F(y) + (d . Z)/h), refined once
    by one more solve after a rejected (or the first) step; the step size follows from err^(-1/4) with
    Gustafsson's predictive controller; J and the factorisations are kept while Newton contracts fast
    (theta <= THETA_REUSE) and the proposed step lies in [0.8, 2] h (RADAU5's default [1, 1.2]
    refactorises on most steps of the arm).  Dense output: the collocation
    polynomial of the last accepted step, which also predicts the next step's stages.
    """

    name = "radau"
    SQ6 = math.sqrt(6.0)
    C = ((4.0 - SQ6) / 10.0, (4.0 + SQ6) / 10.0, 1.0)
    # T and its inverse (exact to the digits given), and the eigenvalues of A^-1
    T = ((0.094438762488975241487, -0.14125529502095420843, 0.030029194105147424492),
         (0.25021312296533331138, 0.204129352293799932, -0.3829421127572619378),
         (1.0, 1.0, 0.0))
    TI = ((4.1787185915519047273, 0.32768282076106238708, 0.52337644549944954804),
          (-4.1787185915519047273, -0.32768282076106238708, 0.47662355450055045196),
          (0.50287263494578687595, -2.5719269498556054292, 0.59603920482822492497))
    GAMMA = 3.6378342527444957322
    ALPHA = 2.6810828736277521339
    BETA = 3.0504301992474105694
    DD = (-(13.0 + 7.0 * SQ6) / 3.0, (-13.0 + 7.0 * SQ6) / 3.0, -1.0 / 3.0)
    MAX_NEWTON = 7
    SAFETY = 0.9
    THETA_REUSE = 0.1            # J is kept after a step whose Newton rate was at most this
    KEEP_LOW, KEEP_HIGH = 0.8, 2.0     # a proposal within [0.8, 2] h keeps h and the factorisations

    def __init__(self, model: Model, dt: float, rtol: float, atol: float, max_step: float,
                 rtol_of: Optional[np.ndarray] = None, atol_of: Optional[np.ndarray] = None) -> None:
        super().__init__(model, dt, rtol, atol, max_step, rtol_of, atol_of)
        self.first = True
        self.reject = False
        self.faccon = 1.0
        self.h_acc = 0.0
        self.err_acc = 1e-2
        self.need_jac = True
        self.fresh_j = False
        self._J: Optional[np.ndarray] = None
        self._M1: Optional[np.ndarray] = None     # (I - h/gamma J)^-1
        self._M2: Optional[np.ndarray] = None     # (I - h/mu J)^-1
        self._h_factored: Optional[float] = None
        self._cont: Optional[Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = None

    def _factor(self, h: float) -> None:
        assert self._J is not None
        n = self._J.shape[0]
        mu = complex(self.ALPHA, -self.BETA)
        self._M1 = np.linalg.inv(np.eye(n) - (h / self.GAMMA) * self._J)
        self._M2 = np.linalg.inv(np.eye(n) - (h / mu) * self._J)
        self._h_factored = h
        self.factorizations += 2            # the real and the complex matrix

    def _wrms(self, v: np.ndarray, scal: np.ndarray) -> float:
        return float(np.sqrt(np.mean((v / scal) ** 2)))

    def advance(self, y: np.ndarray, t: float, t_end: float,
                on_step: Optional[Callable[[float, float], bool]] = None) -> bool:
        self.t = t
        if not t_end > t:
            return True
        n = y.size
        T, TI, C, DD = self.T, self.TI, self.C, self.DD
        mu = complex(self.ALPHA, -self.BETA)
        f0 = self._F(y, t)
        predict = False                     # the last accepted step's polynomial predicts the stages
        h_old = 0.0
        while self.t < t_end:
            if self.need_jac:
                self._J = finite_difference_jacobian(lambda v: self._F(v, self.t), y, f0)
                self.jacobian_updates += 1
                self.need_jac, self.fresh_j = False, True
                self._h_factored = None
            h, last, shortened = self._next_step(t_end)
            if self._h_factored != h:
                self._factor(h)
            assert self._M1 is not None and self._M2 is not None
            if predict:
                assert self._cont is not None
                _, c1, c2, c3 = self._cont
                Z = []
                for ci in C:
                    s = ci * h / h_old
                    Z.append(s * (c1 + (s - (C[1] - 1.0)) * (c2 + (s - (C[0] - 1.0)) * c3)))
            else:
                Z = [np.zeros(n), np.zeros(n), np.zeros(n)]
            W = [TI[i][0] * Z[0] + TI[i][1] * Z[1] + TI[i][2] * Z[2] for i in range(3)]
            scal = self.atol_v + self.rtol_v * np.abs(y)
            self.faccon = max(self.faccon, EPS) ** 0.8
            theta = self.THETA_REUSE      # (a first iteration that converges leaves J good enough)
            failure, slow_factor = "", 1.0
            newt = 0
            dyn_old = thq_old = 0.0
            while True:
                if newt >= self.MAX_NEWTON:
                    failure = "diverged"
                    break
                F = [self._F(y + Z[i], self.t + C[i] * h) for i in range(3)]
                G = [TI[i][0] * F[0] + TI[i][1] * F[1] + TI[i][2] * F[2] for i in range(3)]
                d1 = self._M1 @ (-W[0] + (h / self.GAMMA) * G[0])
                dc = self._M2 @ (-(W[1] + 1j * W[2]) + (h / mu) * (G[1] + 1j * G[2]))
                newt += 1
                self.newton_iterations += 1
                dyno = math.sqrt((np.sum((d1 / scal) ** 2) + np.sum((dc.real / scal) ** 2)
                                  + np.sum((dc.imag / scal) ** 2)) / (3 * n))
                if not math.isfinite(dyno):
                    failure = "diverged"
                    break
                if 1 < newt < self.MAX_NEWTON:
                    thq = dyno / dyn_old
                    theta = thq if newt == 2 else math.sqrt(thq * thq_old)
                    thq_old = thq
                    if theta >= 0.99:
                        failure = "diverged"
                        break
                    self.faccon = theta / (1.0 - theta)
                    dyth = self.faccon * dyno * theta ** (self.MAX_NEWTON - 1 - newt) / self.kappa
                    if dyth >= 1.0:
                        q = max(1e-4, min(20.0, dyth))
                        failure = "slow"
                        slow_factor = 0.8 * q ** (-1.0 / (4.0 + self.MAX_NEWTON - 1 - newt))
                        break
                dyn_old = max(dyno, EPS)
                W[0] = W[0] + d1
                W[1] = W[1] + dc.real
                W[2] = W[2] + dc.imag
                Z = [T[i][0] * W[0] + T[i][1] * W[1] + T[i][2] * W[2] for i in range(3)]
                if self.faccon * dyno <= self.kappa:
                    break
            if failure:
                self.rejected += 1
                self.reject = True
                self.h = h * (slow_factor if failure == "slow" else 0.5)
                if not self.fresh_j:
                    self.retries += 1
                    self.need_jac = True
                self._check_step_size("the Newton iteration does not converge")
                predict = False
                continue
            self.max_newton_iterations = max(self.max_newton_iterations, newt)
            # the error estimate of the embedded formula, filtered by (I - h/gamma J)^-1
            f2 = (DD[0] * Z[0] + DD[1] * Z[1] + DD[2] * Z[2]) / h
            est = (h / self.GAMMA) * (self._M1 @ (f0 + f2))
            err = max(self._wrms(est, scal), 1e-10)
            if err >= 1.0 and (self.first or self.reject):
                est = (h / self.GAMMA) * (self._M1 @ (self._F(y + est, self.t) + f2))
                err = max(self._wrms(est, scal), 1e-10)
            fac = min(self.SAFETY, self.SAFETY * (1 + 2 * self.MAX_NEWTON) / (newt + 2 * self.MAX_NEWTON))
            quot = max(1.0 / 8.0, min(5.0, err ** 0.25 / fac))
            h_new = h / quot
            if not err < 1.0:
                self.rejected += 1
                self.h = h * 0.1 if self.first else h_new
                self.reject = True
                if not self.fresh_j:
                    self.need_jac = True
                self._check_step_size(f"the error test cannot be met (error norm {err:g})")
                predict = False
                continue
            # accepted
            if self.accepted > 0:           # Gustafsson's predictive control
                gus = (self.h_acc / h) * (err * err / self.err_acc) ** 0.25 / self.SAFETY
                quot = max(quot, max(1.0 / 8.0, min(5.0, gus)))
                h_new = h / quot
            self.h_acc = h
            self.err_acc = max(1e-2, err)
            self.first = False
            self.accepted += 1
            z1, z2, z3 = Z
            c1m1, c2m1 = C[0] - 1.0, C[1] - 1.0
            y[:] = y + z3
            k1 = (z2 - z3) / c2m1
            ak = (z1 - z2) / (C[0] - C[1])
            a3 = (ak - z1 / C[0]) / C[1]
            k2 = (ak - k1) / c1m1
            self._cont = (y.copy(), k1, k2, k2 - a3)
            h_old = h
            predict = True
            self.t_prev = self.t
            self.t = t_end if last else self.t + h
            self.step_ends.append(self.t)
            self.step_sizes.append(h)
            f0 = self._F(y, self.t)
            if self.reject:
                h_new = min(h_new, h)
            self.reject = False
            if theta <= self.THETA_REUSE and self.KEEP_LOW <= h_new / h <= self.KEEP_HIGH:
                h_new = h                       # keep J and the factorisations
            elif theta > self.THETA_REUSE:
                self.need_jac = True
            h_new = min(h_new, self.max_step)   # (after the window: a step below max_step still grows to it)
            self.h = max(h_new, self.h) if shortened else h_new
            self.fresh_j = False
            if on_step is not None and on_step(self.t_prev, self.t) is False:
                return False
        return True

    def interpolate(self, tq: float) -> np.ndarray:
        """The dense output at tq in the last accepted step (its collocation polynomial)."""
        assert self._cont is not None
        y1, k1, k2, k3 = self._cont
        h = self.t - self.t_prev
        s = (tq - self.t) / h if h > 0 else 0.0
        c1m1, c2m1 = self.C[0] - 1.0, self.C[1] - 1.0
        return y1 + s * (k1 + (s - c2m1) * (k2 + (s - c1m1) * k3))
