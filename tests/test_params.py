"""AcrobotParams: named sets, validation, lumped constants, Drake conversion."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qtoolkit.core.errors import InputError
from qtoolkit.core.params import (
    TABLE1_ASSUMPTION,
    UNITS,
    AcrobotParams,
    from_drake_params,
    parameter_table_rows,
)


def test_table1_values_are_the_papers_table_with_uniform_rod_centres():
    params = AcrobotParams.table1()
    # Table I of the paper: l1, l2, m1, m2, I1, I2; lc = l/2 is the toolkit's stated assumption.
    assert (params.l1, params.l2, params.m1, params.m2, params.I1, params.I2) == (1.0, 2.0, 1.0, 2.0, 0.083, 0.667)
    assert (params.lc1, params.lc2) == (params.l1 / 2, params.l2 / 2)
    assert (params.g, params.b1, params.b2) == (9.81, 0.0, 0.0)
    assert "lc1 = l1/2" in TABLE1_ASSUMPTION and "lc2 = l2/2" in TABLE1_ASSUMPTION


def test_table1_inertias_are_close_to_uniform_rods():
    # The reason for the lc = l/2 assumption: I = m l²/12 to Table I's three digits.
    params = AcrobotParams.table1()
    np.testing.assert_allclose(params.I1, params.m1 * params.l1**2 / 12, rtol=5e-3)
    np.testing.assert_allclose(params.I2, params.m2 * params.l2**2 / 12, rtol=5e-3)


def test_drake_default_matches_pydrake():
    from pydrake.examples import AcrobotParams as DrakeAcrobotParams

    drake = DrakeAcrobotParams()
    params = AcrobotParams.drake_default()
    assert params.m1 == drake.m1() and params.m2 == drake.m2() and params.l1 == drake.l1()
    assert params.lc1 == drake.lc1() and params.lc2 == drake.lc2()
    assert params.I1 == drake.Ic1() and params.I2 == drake.Ic2()
    assert params.b1 == drake.b1() and params.b2 == drake.b2() and params.g == drake.gravity()


def test_drake_conversion_round_trip():
    from qtoolkit.robots.drake_adapter import to_drake_params

    params = AcrobotParams.table1().replace(b1=0.2, b2=0.3, g=9.8)
    assert from_drake_params(to_drake_params(params)) == params


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"m1": 0.0}, "m1 must be positive"),
        ({"m2": -1.0}, "m2 must be positive"),
        ({"l1": 0.0}, "l1 must be positive"),
        ({"I2": -0.1}, "I2 must be positive"),
        ({"m1": math.nan}, "m1 must be finite"),
        ({"I1": math.inf}, "I1 must be finite"),
        ({"lc1": 1.5}, "lc1 = 1.5 m lies outside its link"),
        ({"lc2": -0.1}, "lc2 = -0.1 m lies outside its link"),
        ({"b1": -0.1}, "b1 must not be negative"),
        ({"g": -9.81}, "g must not be negative"),
        ({"m1": True}, "m1 must be a number"),
        ({"m1": "1"}, "m1 must be a number"),
    ],
)
def test_invalid_values_raise_a_clear_value_error(changes, message):
    with pytest.raises(ValueError, match=message):
        AcrobotParams.table1().replace(**changes)


def test_input_error_is_a_value_error():
    assert issubclass(InputError, ValueError)


def test_replace_refuses_unknown_fields():
    with pytest.raises(InputError, match="no field"):
        AcrobotParams.table1().replace(mass=1.0)


def test_params_are_frozen():
    with pytest.raises(AttributeError):
        AcrobotParams.table1().m1 = 2.0  # type: ignore[misc]


def test_lumped_constants_from_their_definitions():
    # c1..c5 from M and V of two rigid links (see LumpedConstants' docstring), checked at Table I.
    params = AcrobotParams.table1()
    c = params.lumped_constants()
    np.testing.assert_allclose(c.c1, 1.0 * 0.5**2 + 2.0 * 1.0**2 + 0.083, rtol=1e-15)
    np.testing.assert_allclose(c.c2, 2.0 * 1.0**2 + 0.667, rtol=1e-15)
    np.testing.assert_allclose(c.c3, 2.0 * 1.0 * 1.0, rtol=1e-15)
    np.testing.assert_allclose(c.c4, 1.0 * 0.5 + 2.0 * 1.0, rtol=1e-15)
    np.testing.assert_allclose(c.c5, 2.0 * 1.0, rtol=1e-15)


def test_parameter_table_rows_have_a_unit_for_every_field():
    rows = parameter_table_rows(AcrobotParams.table1())
    assert [name for name, _, _ in rows] == list(AcrobotParams.table1().as_dict())
    assert all(unit == UNITS[name] for name, _, unit in rows)
