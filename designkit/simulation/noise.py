"""The measurement noise w(t) of the output s = C z + β + w(t) of the loop (7): one sequence, two back ends.

Sample number ``idx`` of output ``comp`` of trajectory ``traj`` is a standard normal number computed
from a *counter*, not drawn from a stream: the splitmix64 finalizer (Steele, Lea & Flood 2014) of the
key

    key = seed·G₁ ⊕ traj·G₂ ⊕ idx·G₃ ⊕ comp·G₄   (mod 2⁶⁴),

two 53-bit uniforms u₁ ∈ (0, 1], u₂ ∈ [0, 1) from it, and Box–Muller, w = √(−2 ln u₁) cos(2π u₂).
So trajectory k of a batch sees the noise sequence of (seed, k) whatever the other rows are, and the
numpy path (:func:`gauss_noise`) and the compiled kernel (:data:`NUMBA_SOURCE`, generated from the
same constants) produce the same numbers bit for bit (tests).

This module owns the constants; both back ends read them from here.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["GOLDEN", "KEY_MULTIPLIERS", "MIX_MULTIPLIERS", "MIX_SHIFTS", "gauss_noise", "NUMBA_SOURCE"]

#: G₁, the 64-bit golden ratio 2⁶⁴/φ; also the offset of the second uniform's key.
GOLDEN = 0x9E3779B97F4A7C15
#: (G₁, G₂, G₃, G₄): the multipliers of seed, trajectory, sample index and output component in the key.
KEY_MULTIPLIERS = (GOLDEN, 0xD1B54A32D192ED03, 0x8CB92BA72F3D8DD7, 0xF1357AEA2E62A9C5)
#: the two multipliers of the splitmix64 finalizer.
MIX_MULTIPLIERS = (0xBF58476D1CE4E5B9, 0x94D049BB133111EB)
#: the three xor-shifts of the splitmix64 finalizer.
MIX_SHIFTS = (30, 27, 31)

_G = tuple(np.uint64(g) for g in KEY_MULTIPLIERS)
_M = tuple(np.uint64(m) for m in MIX_MULTIPLIERS)
_S = tuple(np.uint64(s) for s in MIX_SHIFTS)


def _mix(x: np.ndarray) -> np.ndarray:
    """The splitmix64 finalizer, elementwise on uint64 (wrapping multiplication)."""
    x = (x ^ (x >> _S[0])) * _M[0]
    x = (x ^ (x >> _S[1])) * _M[1]
    return x ^ (x >> _S[2])


def gauss_noise(seed: int, traj: Any, idx: Any, comp: Any) -> np.ndarray:
    """Standard normal sample number ``idx`` of output ``comp`` of trajectory ``traj``.

    Counter-based (splitmix64 hash of (seed, traj, idx, comp), Box–Muller; module docstring), so the
    noise seen by trajectory number ``traj`` does not depend on the other trajectories or on the
    integration path.

    Parameters
    ----------
    seed : int
        The run's seed (reduced mod 2⁶⁴).
    traj : int or array_like of int
        Trajectory numbers k (rows of the batch).
    idx : int or array_like of int
        Sample numbers: sample j holds on [j·noise_dt, (j + 1)·noise_dt).
    comp : int or array_like of int
        Output components, 0 ≤ comp < p.

    Returns
    -------
    ndarray
        The samples, broadcast over ``traj``, ``idx``, ``comp``.
    """
    with np.errstate(over="ignore"):
        s = np.uint64(seed & 0xFFFFFFFFFFFFFFFF)
        key = (
            (s * _G[0])
            ^ (np.asarray(traj).astype(np.uint64) * _G[1])
            ^ (np.asarray(idx).astype(np.uint64) * _G[2])
            ^ (np.asarray(comp).astype(np.uint64) * _G[3])
        )
        a = _mix(key)
        bb = _mix(a ^ _G[0])
    u1 = ((a >> np.uint64(11)).astype(np.float64) + 0.5) * (1.0 / 9007199254740992.0)
    u2 = (bb >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)


def _hex(x: int) -> str:
    return f"0x{x:016X}"


#: numba source of ``_mix`` and ``_gauss(seed, traj, idx, comp)``, the same function as
#: :func:`gauss_noise` for one sample (inlined into every generated kernel module).
NUMBA_SOURCE = f"""
@njit(cache=True)
def _mix(x):
    x = (x ^ (x >> np.uint64({MIX_SHIFTS[0]}))) * np.uint64({_hex(MIX_MULTIPLIERS[0])})
    x = (x ^ (x >> np.uint64({MIX_SHIFTS[1]}))) * np.uint64({_hex(MIX_MULTIPLIERS[1])})
    return x ^ (x >> np.uint64({MIX_SHIFTS[2]}))


@njit(cache=True)
def _gauss(seed, traj, idx, comp):
    key = ((np.uint64(seed) * np.uint64({_hex(KEY_MULTIPLIERS[0])}))
           ^ (np.uint64(traj) * np.uint64({_hex(KEY_MULTIPLIERS[1])}))
           ^ (np.uint64(idx) * np.uint64({_hex(KEY_MULTIPLIERS[2])}))
           ^ (np.uint64(comp) * np.uint64({_hex(KEY_MULTIPLIERS[3])})))
    a = _mix(key)
    b = _mix(a ^ np.uint64({_hex(GOLDEN)}))
    u1 = (float(a >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)
    u2 = float(b >> np.uint64(11)) * (1.0 / 9007199254740992.0)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
"""
