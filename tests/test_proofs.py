"""Every claim module in proofs/ (everyone's) runs, is well-formed, and PASSes."""

from __future__ import annotations

import json

import pytest

import proofs
from designkit.claims import ClaimResult

MODULES = proofs.claim_modules()


def test_claim_ids_are_unique():
    ids = [m.CLAIM_ID for m in MODULES]
    assert len(ids) == len(set(ids)), ids


def test_the_foundation_claims_are_registered():
    ids = {m.CLAIM_ID for m in MODULES}
    expected = {"moving_frame_4", "embedding_5", "target_equilibrium", "rotational_symmetry", "reflection_u0",
                "error_dynamics_8", "kc_identity", "identity_10", "observability_pm_umax", "lemma1_bound"}
    assert expected <= ids


@pytest.mark.parametrize("mod", MODULES, ids=[m.__name__.split(".")[-1] for m in MODULES])
def test_claim_passes(mod):
    for attr in ("CLAIM_ID", "STATEMENT", "METHOD", "SECTION"):
        value = getattr(mod, attr)
        assert isinstance(value, str) and value.strip(), f"{mod.__name__}.{attr} is empty"
    result = mod.check()
    assert isinstance(result, ClaimResult)
    assert result.id == mod.CLAIM_ID
    json.dumps(result.to_dict())  # evidence is JSON-ready
    assert result.status == "PASS", f"{result.id}: {result.status} — {result.evidence}"
    if result.margin is not None:
        assert result.margin >= 0, f"{result.id} passes with a negative margin {result.margin}"
