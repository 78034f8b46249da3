"""The HIL contract's version is one number: rig_sim's read-only parameter, the constant,
and what docs/hil.md states."""

from __future__ import annotations

from pathlib import Path

import pytest

from rig_common.contract import CONTRACT_VERSION
from rig_common.parameter_spec import resolve
from rig_sim.core.rig_station import PARAMETERS

DOC = Path(__file__).resolve().parents[2] / "docs" / "hil.md"


def test_rig_sim_states_the_contract_version_and_refuses_another():
    spec = next(s for s in PARAMETERS if s.name == "contract_version")
    assert spec.default == CONTRACT_VERSION and spec.read_only
    with pytest.raises(ValueError, match="contract_version"):
        resolve(PARAMETERS, {"contract_version": CONTRACT_VERSION + 1})


def test_the_doc_states_the_same_version():
    assert f"**Contract version: {CONTRACT_VERSION}.**" in DOC.read_text()
