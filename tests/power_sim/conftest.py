"""Fixtures for the power_sim tests (no ROS needed)."""

from __future__ import annotations

import json
import tomllib

import pytest

import power_sim as ps
from power_sim.case import CASES_DIR


@pytest.fixture(scope="session")
def case():
    return ps.load_case("ieee14")


@pytest.fixture
def make_variant(tmp_path):
    """make_variant(edit) -> the ieee14 case with edit(doc) applied to its document."""
    def make(edit):
        doc = tomllib.loads((CASES_DIR / "ieee14.toml").read_text())
        edit(doc)
        p = tmp_path / "variant.json"
        p.write_text(json.dumps(doc))
        return ps.load_case(p)
    return make


def _edit_zero_and_nonzero_time_constants(doc):
    doc["machine"][0]["governor"]["T2"] = 0.5  # hydro reset term active
    doc["machine"][1]["governor"]["T3"] = 0.0  # servo lag removed: algebraic
    doc["machine"][0]["avr"]["TR"] = 0.02  # input filter active
    doc["case"]["condenser_mechanical_power"] = "hold_initial"


@pytest.fixture
def time_constant_variant(make_variant):
    """ieee14 with a governor T2 and an AVR TR made non-zero, a servo T3 made zero, and the
    condensers holding their initial mechanical power: the branches the data does not use."""
    return make_variant(_edit_zero_and_nonzero_time_constants)
