"""The compiled fast path: a numba Dormand–Prince pair (DOP853 or DOPRI5) over SIMD lanes of
trajectories, generated per loop and per method.

For one closed loop (system matrices, gain structure, law, monitor) this module writes the
Python source of a numba module and imports it from an on-disk cache directory
(``$DESIGNKIT_CACHE_DIR`` or ``~/.cache/designkit/simkernels``), so numba's ``cache=True`` keeps the
machine code across runs; the file name is a hash of the source.

Design (measured on the 2-core AVX-512 class machine of ``notes/simulation-anchors.md``):

* Trajectories run in blocks of up to ``LANES = 32`` lanes; every lane has its own t, h, error
  history and events, and the innermost loops run over lanes so LLVM vectorizes them.  A lane
  whose trajectory finished is refilled with the next trajectory of its chunk, so one slow
  trajectory does not idle the block; chunks are pulled by worker threads (the kernel releases the GIL;
  plain threads compile much faster than numba's ``parallel=True``).
* The right-hand side is generated with the nonzero entries of A, B, b, C as literals; the gain
  K = K₀ + α K₁ is a runtime input, so one kernel serves every α and every fixed K.
* The law's ``kernel_source`` is inlined after an AST rewrite that keeps it vectorizable:
  ``math.exp``/``math.tanh`` become :func:`_vexp`/:func:`_vtanh` below (no SVML on this CPU, and a
  libm call in a lane loop blocks vectorization) and ``x ** p[i]`` with an integral parameter
  becomes repeated multiplication.  Anything else (``math.sin``, …) still compiles, scalar.
* The step-size controller's exponents are dyadic (DOPRI5 11/64 and 5/128, DOP853 15/128 and
  5/128) so that err^{expo} is a product of nested square roots (vectorizable); see
  :mod:`designkit.simulation.numpy_path` and :class:`~designkit.simulation.tableau.RungeKuttaPair`.
* DOP853 (12 stages + FSAL, 16 rows of k per lane block) measured ≈ 113–120 ns per lane-step
  against DOPRI5's ≈ 63–68 ns, and 3.4× fewer steps at the same final accuracy where accuracy
  bounds the step (α = 0.5 and 3): ≈ 1.9× the throughput.  Its 7th-order dense output needs three
  more stages; they are evaluated per lane, scalar (``_rhs1``), only on steps with a sample or an
  event.  Each method is its own generated module (DOP853 compiles in ≈ 15–20 s cold, DOPRI5 ≈ 9 s).
* All per-block data sit in one flat array ``W`` in rows of ``LANES`` doubles at compile-time
  offsets; each stage is one generated lane loop (stage sum fused with the vector field, k_s
  written in place); law parameters ``p[i]`` are read once before the loop (inside a branch they
  became masked gathers); the per-lane metrics are inlined as plain products (a tuple-returning
  helper and ``** 2`` kept LLVM from vectorizing the step-control loop).  Measured ≈ 52 ns CPU per
  lane-step (one DOPRI5 step of one trajectory, six right-hand sides) per thread.
* The law's tanh is ≈ a quarter of that (≈ 38 ns per lane-step with a rational stand-in) and
  latency-bound: Estrin's scheme for P₁₆ (depth 5 instead of Horner's 16) measured ≈ 52 → 49 ns
  but +1.2 s of numba compile per kernel, so it is not used (cold test budget).  Dividing less
  (1/a + 1/b as one quotient) measured no gain, nor did 16 or 64 lanes.  Two threads scale
  1.6–1.8×, as a pure-compute numba loop on this 2-vCPU machine does.
* Stiffness (the transition band of smooth laws, the observer mode ≈ −α): the PI controller keeps
  h at the stability boundary without oscillating; h|λ| is estimated on each accepted step
  (Hairer's test) and the count of stiff steps is reported per trajectory (``n_stiff``); where
  that bounds the step (large α), ``method='auto'`` takes DOPRI5 (``engine.choose_method``).

_vexp(x) = P₁₆(x/2¹⁰)^{2¹⁰} with P₁₆ the degree-16 Taylor polynomial (truncation < 5e−18 relative
for |x| ≤ 709), relative error ≲ 3e−13 after the squarings (rounding doubles at each squaring);
_vtanh(x) = (e − 1)/(e + 1) with e = P₁₆(2x/2⁶)^{2⁶} and x clipped to [−20, 20]
(|tanh(20) − 1| < 1e−17); absolute error ≲ 1e−14 (tests).
"""

from designkit.simulation.kernel.codegen import kernel_source_for
from designkit.simulation.kernel.loader import (
    _module_for,  # noqa: F401 - the tests reach the memo
    cache_dir,
    compile_kernel,
    integrate_compiled,
    n_threads,
)
from designkit.simulation.kernel.templates import LANES

__all__ = ["integrate_compiled", "kernel_source_for", "compile_kernel", "cache_dir", "n_threads", "LANES"]
