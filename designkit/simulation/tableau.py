"""The Dormand–Prince 5(4) pair (DOPRI5) used by every integration path of the simulator.

Butcher tableau of Dormand & Prince (1980) with the FSAL property (the seventh stage is the
right-hand side at the new point), the embedded 4th-order weights for error control, and the
4th-order continuous extension of Shampine (1986) for dense output, in the form used by Hairer,
Nørsett & Wanner, *Solving ODEs I*, II.6 (and by scipy's RK45).  The tests check the order
conditions of this tableau independently.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["C", "A", "B", "B4", "E", "P", "N_STAGES", "RungeKuttaPair", "DOPRI5", "DOP853", "METHODS"]

N_STAGES = 7

C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])

A = np.zeros((7, 7))
A[1, :1] = [1 / 5]
A[2, :2] = [3 / 40, 9 / 40]
A[3, :3] = [44 / 45, -56 / 15, 32 / 9]
A[4, :4] = [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729]
A[5, :5] = [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]
A[6, :6] = [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84]

#: 5th-order weights (the propagated solution; equal to the last row of A: FSAL).
B = A[6].copy()
#: embedded 4th-order weights.
B4 = np.array([5179 / 57600, 0.0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40])
#: error weights: local error estimate h Σ E_j k_j = y5 − y4.
E = B - B4

#: dense output y(t + θh) = y + h Σ_j k_j (P[j,0] θ + P[j,1] θ² + P[j,2] θ³ + P[j,3] θ⁴).
P = np.array(
    [
        [1, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
        [0, 0, 0, 0],
        [0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
        [0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
        [0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
        [0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
        [0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
    ]
)


# ---------------------------------------------------------------------------------------------
# DOP853: the Dormand–Prince 8(5,3) pair of Hairer's dop853.f (Hairer, Nørsett & Wanner, *Solving
# ODEs I*, II.10), 12 stages + FSAL, error estimator of order 5 corrected by one of order 3, and
# the 7th-order continuous extension that costs three more stages (rows 13–15 of A).  The
# numbers are those of dop853.f as shipped by scipy (``scipy.integrate._ivp.dop853_coefficients``);
# the tests check them against scipy and against the order conditions.
# ---------------------------------------------------------------------------------------------

DOP853_N_STAGES = 12
DOP853_C = np.array(
    [
        0.0,
        0.05260015195876773,
        0.0789002279381516,
        0.1183503419072274,
        0.2816496580927726,
        0.3333333333333333,
        0.25,
        0.3076923076923077,
        0.6512820512820513,
        0.6,
        0.8571428571428571,
        1.0,
        1.0,
        0.1,
        0.2,
        0.7777777777777778,
    ]
)
DOP853_A = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.05260015195876773, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [
            0.0197250569845379,
            0.0591751709536137,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            0.02958758547680685,
            0.0,
            0.08876275643042054,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            0.2413651341592667,
            0.0,
            -0.8845494793282861,
            0.924834003261792,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            0.037037037037037035,
            0.0,
            0.0,
            0.17082860872947386,
            0.12546768756682242,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            0.037109375,
            0.0,
            0.0,
            0.17025221101954405,
            0.06021653898045596,
            -0.017578125,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            0.03709200011850479,
            0.0,
            0.0,
            0.17038392571223998,
            0.10726203044637328,
            -0.015319437748624402,
            0.008273789163814023,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            0.6241109587160757,
            0.0,
            0.0,
            -3.3608926294469414,
            -0.868219346841726,
            27.59209969944671,
            20.154067550477894,
            -43.48988418106996,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            0.47766253643826434,
            0.0,
            0.0,
            -2.4881146199716677,
            -0.590290826836843,
            21.230051448181193,
            15.279233632882423,
            -33.28821096898486,
            -0.020331201708508627,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            -0.9371424300859873,
            0.0,
            0.0,
            5.186372428844064,
            1.0914373489967295,
            -8.149787010746927,
            -18.52006565999696,
            22.739487099350505,
            2.4936055526796523,
            -3.0467644718982196,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            2.273310147516538,
            0.0,
            0.0,
            -10.53449546673725,
            -2.0008720582248625,
            -17.9589318631188,
            27.94888452941996,
            -2.8589982771350235,
            -8.87285693353063,
            12.360567175794303,
            0.6433927460157636,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            0.054293734116568765,
            0.0,
            0.0,
            0.0,
            0.0,
            4.450312892752409,
            1.8915178993145003,
            -5.801203960010585,
            0.3111643669578199,
            -0.1521609496625161,
            0.20136540080403034,
            0.04471061572777259,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            0.056167502283047954,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.25350021021662483,
            -0.2462390374708025,
            -0.12419142326381637,
            0.15329179827876568,
            0.00820105229563469,
            0.007567897660545699,
            -0.008298,
            0.0,
            0.0,
            0.0,
        ],
        [
            0.03183464816350214,
            0.0,
            0.0,
            0.0,
            0.0,
            0.028300909672366776,
            0.053541988307438566,
            -0.05492374857139099,
            0.0,
            0.0,
            -0.00010834732869724932,
            0.0003825710908356584,
            -0.00034046500868740456,
            0.1413124436746325,
            0.0,
            0.0,
        ],
        [
            -0.42889630158379194,
            0.0,
            0.0,
            0.0,
            0.0,
            -4.697621415361164,
            7.683421196062599,
            4.06898981839711,
            0.3567271874552811,
            0.0,
            0.0,
            0.0,
            -0.0013990241651590145,
            2.9475147891527724,
            -9.15095847217987,
            0.0,
        ],
    ]
)
#: 8th-order weights (= row 12 of DOP853_A: FSAL).
DOP853_B = DOP853_A[12, :12].copy()
#: error weights of the 5th- and 3rd-order estimates over k₁..k₁₃.
DOP853_E5 = np.array(
    [
        0.01312004499419488,
        0.0,
        0.0,
        0.0,
        0.0,
        -1.2251564463762044,
        -0.4957589496572502,
        1.6643771824549864,
        -0.35032884874997366,
        0.3341791187130175,
        0.08192320648511571,
        -0.022355307863886294,
        0.0,
    ]
)
DOP853_E3 = np.array(
    [
        -0.18980075407240762,
        0.0,
        0.0,
        0.0,
        0.0,
        4.450312892752409,
        1.8915178993145003,
        -5.801203960010585,
        -0.4226823213237919,
        -0.1521609496625161,
        0.20136540080403034,
        0.02265179219836082,
        0.0,
    ]
)
#: dense output: rows 3..6 of the interpolant's coefficients are h·DOP853_D @ (k₁..k₁₆).
DOP853_D = np.array(
    [
        [
            -8.428938276109013,
            0.0,
            0.0,
            0.0,
            0.0,
            0.5667149535193777,
            -3.0689499459498917,
            2.38466765651207,
            2.117034582445028,
            -0.871391583777973,
            2.2404374302607883,
            0.6315787787694688,
            -0.08899033645133331,
            18.148505520854727,
            -9.194632392478356,
            -4.436036387594894,
        ],
        [
            10.427508642579134,
            0.0,
            0.0,
            0.0,
            0.0,
            242.28349177525817,
            165.20045171727028,
            -374.5467547226902,
            -22.113666853125306,
            7.733432668472264,
            -30.674084731089398,
            -9.332130526430229,
            15.697238121770845,
            -31.139403219565178,
            -9.35292435884448,
            35.81684148639408,
        ],
        [
            19.985053242002433,
            0.0,
            0.0,
            0.0,
            0.0,
            -387.0373087493518,
            -189.17813819516758,
            527.8081592054236,
            -11.57390253995963,
            6.8812326946963,
            -1.0006050966910838,
            0.7777137798053443,
            -2.778205752353508,
            -60.19669523126412,
            84.32040550667716,
            11.99229113618279,
        ],
        [
            -25.69393346270375,
            0.0,
            0.0,
            0.0,
            0.0,
            -154.18974869023643,
            -231.5293791760455,
            357.6391179106141,
            93.40532418362432,
            -37.45832313645163,
            104.0996495089623,
            29.8402934266605,
            -43.53345659001114,
            96.32455395918828,
            -39.17726167561544,
            -149.72683625798564,
        ],
    ]
)

for _arr in (C, A, B, B4, E, P, DOP853_C, DOP853_A, DOP853_B, DOP853_E5, DOP853_E3, DOP853_D):
    _arr.setflags(write=False)


@dataclass(frozen=True, eq=False)
class RungeKuttaPair:
    """An explicit embedded pair with the FSAL property, as every integration path consumes it.

    ``A`` is (s + 1, s + 1): rows 1..s − 1 are the stages, row s the propagating weights (the
    FSAL stage k_{s+1} = f(t + h, y_new) is the next step's k₁).  The step-size controller is
    Hairer's PI controller fac = err^{expo} / err_prev^{beta} / safe, clipped to
    [1/grow, shrink]; both exponents are sums of 2^{−k} (``*_halvings`` lists the k), so the
    compiled kernel takes them with square roots only.  Stage ``s − 1`` has c = 1: the stiffness
    estimate h|λ| ≈ h‖k_{s+1} − k_s‖/‖y_new − y_s‖ (Hairer's test) uses it.

    The pair owns every constant of its controller — ``safe`` (the safety factor 0.9 of dopri5.f and
    dop853.f) and ``facold_min`` (the floor 1e-4 of err_prev, so that err_prev^β ≥ 1e-4^β) included —
    and both back ends (:mod:`~designkit.simulation.numpy_path`, :mod:`~designkit.simulation.kernel`)
    read them from here.

    Attributes
    ----------
    name : str
        ``"dopri5"`` or ``"dop853"``.
    order : int
        Order q of the propagated solution (the starting step uses (0.01/m)^{1/q}).
    s : int
        Number of stages before the FSAL stage.
    A, C : ndarray
        The Butcher matrix, (s + 1, s + 1), and the nodes, (s + 1,).
    E, E5, E3 : ndarray or None
        Error weights (see the field comment).
    expo_halvings, beta_halvings : tuple of int
        The k of the dyadic exponents expo = Σ 2^{−k}, β = Σ 2^{−k}.
    shrink, grow : float
        fac is clipped to [1/grow, shrink] (h_new = h/fac).
    stiff_boundary : float
        h|λ| above which an accepted step counts as stiff (≈ the real stability boundary).
    safe : float
        Safety factor of the controller.
    facold_min : float
        Floor of err_prev in the PI term.
    """

    name: str
    order: int
    s: int
    A: np.ndarray
    C: np.ndarray
    #: error weights: DOPRI5 one estimate E; DOP853 the pair (E5, E3) combined as in dop853.f
    E: np.ndarray | None
    E5: np.ndarray | None
    E3: np.ndarray | None
    expo_halvings: tuple[int, ...]
    beta_halvings: tuple[int, ...]
    shrink: float
    grow: float
    stiff_boundary: float
    safe: float = 0.9
    facold_min: float = 1e-4

    @property
    def expo(self) -> float:
        """The exponent of err in the controller, Σ 2^{−k} over ``expo_halvings``."""
        return sum(2.0 ** (-k) for k in self.expo_halvings)

    @property
    def beta(self) -> float:
        """The exponent β of err_prev in the controller, Σ 2^{−k} over ``beta_halvings``."""
        return sum(2.0 ** (-k) for k in self.beta_halvings)


#: DOPRI5 with the controller of Hairer's dopri5.f: expo 0.2 − 0.75β ≈ 11/64, β = 0.04 ≈ 5/128,
#: 0.2 ≤ h_new/h ≤ 10; stability boundary on the negative real axis ≈ −3.3.
DOPRI5 = RungeKuttaPair(
    name="dopri5",
    order=5,
    s=6,
    A=A,
    C=C,
    E=E,
    E5=None,
    E3=None,
    expo_halvings=(3, 5, 6),
    beta_halvings=(5, 7),
    shrink=5.0,
    grow=10.0,
    stiff_boundary=3.25,
)
#: DOP853 with dop853.f's controller for β = 0.04: expo 1/8 − 0.2β ≈ 15/128, β ≈ 5/128,
#: 1/3 ≤ h_new/h ≤ 6; stability boundary ≈ −6.1.
DOP853 = RungeKuttaPair(
    name="dop853",
    order=8,
    s=12,
    A=DOP853_A[:13, :13],
    C=DOP853_C[:13],
    E=None,
    E5=DOP853_E5,
    E3=DOP853_E3,
    expo_halvings=(4, 5, 6, 7),
    beta_halvings=(5, 7),
    shrink=3.0,
    grow=6.0,
    stiff_boundary=6.1,
)
METHODS = {"dopri5": DOPRI5, "dop853": DOP853}
