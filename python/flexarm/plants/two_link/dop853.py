"""The NumPy twin of the two-link arm, part 4c: the DOP853 integrator (docs/model.md §6), beside radau.py;
the core's is cpp/src/integrators/dop853.cpp."""
from __future__ import annotations

import math
from typing import Callable, Optional, Tuple

import numpy as np

from .integrators import ErrorControlled
from .model import Model


class Dop853Integrator(ErrorControlled):
    """Dormand & Prince's explicit Runge-Kutta pair of order 8(5,3) with error control and the seventh-order
    dense output (docs/model.md §6), as the core's Dop853Integrator (cpp/src/integrators/dop853.cpp),
    which follows Hairer, Norsett & Wanner's DOP853.

    Twelve stages, the last at the step's end; the new state's F is the next step's first stage.  The
    error estimate blends the embedded fifth- and third-order formulas (err = h e5^2 / sqrt(n (e5^2 +
    0.01 e3^2)), weights atol + rtol max(|y|, |y+|)); the step follows 0.9 err^-(1/8 - beta/5) err_prev^beta
    within [h/3, 6h] (Lund's stabilisation, ``BETA``), and a rejected step does not grow the next.  The
    interpolant's three extra stages are evaluated only for a step that is interpolated.
    """

    name = "dop853"
    C = (
        0, 0.05260015195876773, 0.0789002279381516, 0.1183503419072274, 0.2816496580927726, 0.3333333333333333,
        0.25, 0.3076923076923077, 0.6512820512820513, 0.6, 0.8571428571428571, 1.0, 1.0, 0.1, 0.2,
        0.7777777777777778)
    A = (
        (),
        (0.05260015195876773,),
        (0.0197250569845379, 0.0591751709536137),
        (0.02958758547680685, 0, 0.08876275643042054),
        (0.2413651341592667, 0, -0.8845494793282861, 0.924834003261792),
        (0.037037037037037035, 0, 0, 0.17082860872947386, 0.12546768756682242),
        (0.037109375, 0, 0, 0.17025221101954405, 0.06021653898045596, -0.017578125),
        (0.03709200011850479, 0, 0, 0.17038392571223998, 0.10726203044637328, -0.015319437748624402,
         0.008273789163814023),
        (0.6241109587160757, 0, 0, -3.3608926294469414, -0.868219346841726, 27.59209969944671, 20.154067550477894,
         -43.48988418106996),
        (0.47766253643826434, 0, 0, -2.4881146199716677, -0.590290826836843, 21.230051448181193, 15.279233632882423,
         -33.28821096898486, -0.020331201708508627),
        (-0.9371424300859873, 0, 0, 5.186372428844064, 1.0914373489967295, -8.149787010746927, -18.52006565999696,
         22.739487099350505, 2.4936055526796523, -3.0467644718982196),
        (2.273310147516538, 0, 0, -10.53449546673725, -2.0008720582248625, -17.9589318631188, 27.94888452941996,
         -2.8589982771350235, -8.87285693353063, 12.360567175794303, 0.6433927460157636),
        (0.054293734116568765, 0, 0, 0, 0, 4.450312892752409, 1.8915178993145003, -5.801203960010585,
         0.3111643669578199, -0.1521609496625161, 0.20136540080403034, 0.04471061572777259),
        (0.056167502283047954, 0, 0, 0, 0, 0, 0.25350021021662483, -0.2462390374708025, -0.12419142326381637,
         0.15329179827876568, 0.00820105229563469, 0.007567897660545699, -0.008298),
        (0.03183464816350214, 0, 0, 0, 0, 0.028300909672366776, 0.053541988307438566, -0.05492374857139099, 0, 0,
         -0.00010834732869724932, 0.0003825710908356584, -0.00034046500868740456, 0.1413124436746325),
        (-0.42889630158379194, 0, 0, 0, 0, -4.697621415361164, 7.683421196062599, 4.06898981839711,
         0.3567271874552811, 0, 0, 0, -0.0013990241651590145, 2.9475147891527724, -9.15095847217987),
    )
    E3 = (
        -0.18980075407240762, 0, 0, 0, 0, 4.450312892752409, 1.8915178993145003, -5.801203960010585,
        -0.4226823213237919, -0.1521609496625161, 0.20136540080403034, 0.02265179219836082)
    E5 = (
        0.01312004499419488, 0, 0, 0, 0, -1.2251564463762044, -0.4957589496572502, 1.6643771824549864,
        -0.35032884874997366, 0.3341791187130175, 0.08192320648511571, -0.022355307863886294)
    D = (
        (-8.428938276109013, 0, 0, 0, 0, 0.5667149535193777, -3.0689499459498917, 2.38466765651207,
         2.117034582445028, -0.871391583777973, 2.2404374302607883, 0.6315787787694688, -0.08899033645133331,
         18.148505520854727, -9.194632392478356, -4.436036387594894),
        (10.427508642579134, 0, 0, 0, 0, 242.28349177525817, 165.20045171727028, -374.5467547226902,
         -22.113666853125306, 7.733432668472264, -30.674084731089398, -9.332130526430229, 15.697238121770845,
         -31.139403219565178, -9.35292435884448, 35.81684148639408),
        (19.985053242002433, 0, 0, 0, 0, -387.0373087493518, -189.17813819516758, 527.8081592054236,
         -11.57390253995963, 6.8812326946963, -1.0006050966910838, 0.7777137798053443, -2.778205752353508,
         -60.19669523126412, 84.32040550667716, 11.99229113618279),
        (-25.69393346270375, 0, 0, 0, 0, -154.18974869023643, -231.5293791760455, 357.6391179106141,
         93.40532418362432, -37.45832313645163, 104.0996495089623, 29.8402934266605, -43.53345659001114,
         96.32455395918828, -39.17726167561544, -149.72683625798564),
    )
    STAGES, MAIN = 16, 12
    SAFETY, SHRINK, GROW = 0.9, 3.0, 1.0 / 6.0          # h/3 <= h_new <= 6 h
    BETA = 0.08
    EXPO = 0.125 - 0.2 * BETA

    def __init__(self, model: Model, dt: float, rtol: float, atol: float, max_step: float,
                 rtol_of: Optional[np.ndarray] = None, atol_of: Optional[np.ndarray] = None) -> None:
        super().__init__(model, dt, rtol, atol, max_step, rtol_of, atol_of)
        self.reject = False
        self.facold = 1e-4
        self.rhs_evaluations = 0
        self._K: Optional[np.ndarray] = None        # the last accepted step's stages (rows), F at its end last
        self._y0: Optional[np.ndarray] = None      # the step's ends
        self._y1: Optional[np.ndarray] = None
        self._cont: Optional[np.ndarray] = None     # the interpolant's 8 coefficient vectors

    def _f(self, y: np.ndarray, t: float) -> np.ndarray:
        self.rhs_evaluations += 1
        return self._F(y, t)

    @classmethod
    def stages(cls, f: Callable[[np.ndarray, float], np.ndarray], t: float, y: np.ndarray, h: float,
               k0: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """The step's twelve stages K (rows; K[0] = k0 = f(y, t)) and the eighth-order solution."""
        K = np.zeros((cls.MAIN + 1, y.size))
        K[0] = k0
        for s in range(1, cls.MAIN):
            K[s] = f(y + h * (np.asarray(cls.A[s]) @ K[:s]), t + cls.C[s] * h)
        return K, y + h * (np.asarray(cls.A[cls.MAIN]) @ K[:cls.MAIN])

    @classmethod
    def error_norm(cls, K: np.ndarray, y: np.ndarray, ynew: np.ndarray, h: float, rtol, atol) -> float:
        """The step's error in the weighted RMS norm (Hairer's blend of the fifth- and third-order estimates)."""
        w = 1.0 / (atol + rtol * np.maximum(np.abs(y), np.abs(ynew)))
        s5 = float(np.sum((np.asarray(cls.E5) @ K[:cls.MAIN] * w) ** 2))
        s3 = float(np.sum((np.asarray(cls.E3) @ K[:cls.MAIN] * w) ** 2))
        deno = s5 + 0.01 * s3
        if not deno > 0.0:
            deno = 1.0
        return h * s5 / math.sqrt(y.size * deno)

    @classmethod
    def dense(cls, f: Callable[[np.ndarray, float], np.ndarray], t: float, y0: np.ndarray, y1: np.ndarray,
              h: float, K: np.ndarray) -> np.ndarray:
        """The interpolant's coefficients (8 rows) of the step from (t, y0) to y1 with stages K (13 rows: the
        twelve and F at y1); evaluates its three extra stages."""
        Kx = np.zeros((cls.STAGES, y0.size))
        Kx[:cls.MAIN + 1] = K
        for s in range(cls.MAIN + 1, cls.STAGES):
            Kx[s] = f(y0 + h * (np.asarray(cls.A[s]) @ Kx[:s]), t + cls.C[s] * h)
        dy = y1 - y0
        bspl = h * Kx[0] - dy
        return np.vstack([y0, dy, bspl, dy - h * Kx[cls.MAIN] - bspl, h * (np.asarray(cls.D) @ Kx)])

    @staticmethod
    def evaluate(cont: np.ndarray, s: float) -> np.ndarray:
        """The interpolant at the step's fraction s."""
        s1 = 1.0 - s
        p = cont[4] + s * (cont[5] + s1 * (cont[6] + s * cont[7]))
        return cont[0] + s * (cont[1] + s1 * (cont[2] + s * (cont[3] + s1 * p)))

    def advance(self, y: np.ndarray, t: float, t_end: float,
                on_step: Optional[Callable[[float, float], bool]] = None) -> bool:
        self.t = t
        if not t_end > t:
            return True
        k0 = self._f(y, t)
        while self.t < t_end:
            h, last, shortened = self._next_step(t_end)
            K, ynew = self.stages(self._f, self.t, y, h, k0)
            err = self.error_norm(K, y, ynew, h, self.rtol_v, self.atol_v)
            fac11 = err ** self.EXPO if err >= 0.0 and math.isfinite(err) else math.nan
            if not err <= 1.0:
                self.rejected += 1
                self.h = h / min(self.SHRINK, fac11 / self.SAFETY) if math.isfinite(fac11) else h / self.SHRINK
                self.reject = True
                self._check_step_size(f"the error test cannot be met (error norm {err:g})")
                continue
            h_new = h / max(self.GROW, min(self.SHRINK, fac11 / self.facold ** self.BETA / self.SAFETY))
            self.facold = max(err, 1e-4)
            if self.reject:
                h_new = min(h_new, h)
            self.reject = False
            self.accepted += 1
            self._y0, self._y1 = y.copy(), ynew
            y[:] = ynew
            self.t_prev = self.t
            self.t = t_end if last else self.t + h
            self.step_ends.append(self.t)
            self.step_sizes.append(h)
            K[self.MAIN] = self._f(y, self.t)
            self._K, self._cont = K, None
            h_new = min(h_new, self.max_step)
            self.h = max(h_new, self.h) if shortened else h_new
            go_on = on_step is None or on_step(self.t_prev, self.t) is not False
            k0 = K[self.MAIN]
            if not go_on:
                return False
        return True

    def interpolate(self, tq: float) -> np.ndarray:
        """The dense output at tq in the last accepted step (while on_step runs: its extra stages are
        evaluated on the first call)."""
        assert self._K is not None and self._y0 is not None and self._y1 is not None
        h = self.t - self.t_prev
        if self._cont is None:
            self._cont = self.dense(self._f, self.t_prev, self._y0, self._y1, h, self._K)
        return self.evaluate(self._cont, (tq - self.t_prev) / h if h > 0 else 1.0)
