"""The Dormand–Prince 5(4) pair (DOPRI5) used by every integration path of the simulator.

Butcher tableau of Dormand & Prince (1980) with the FSAL property (the seventh stage is the
right-hand side at the new point), the embedded 4th-order weights for error control, and the
4th-order continuous extension of Shampine (1986) for dense output, in the form used by Hairer,
Nørsett & Wanner, *Solving ODEs I*, II.6 (and by scipy's RK45).  The tests check the order
conditions of this tableau independently.
"""

from __future__ import annotations

import numpy as np

__all__ = ["C", "A", "B", "B4", "E", "P", "N_STAGES"]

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

for _arr in (C, A, B, B4, E, P):
    _arr.setflags(write=False)
