"""Units: declared on the model's variables and time, carried through linearisation and discretisation."""

import pytest

import mpcgen
from conftest import MODELS
from mpcgen import ModelBuilder
from mpcgen.plant.lti import similarity_transform


def small(time_unit="s"):
    b = ModelBuilder("small", time_unit=time_unit)
    k = b.parameter("k", 2.0, unit="1/min")
    x = b.state("x", unit="K")
    u = b.input("u", unit="W")
    w = b.disturbance("w", unit="K/min")
    b.dynamics(x=-k * x + u + w)
    b.output("x", x, unit="degC")
    b.operating_point(fixed={"u": 0.0}, solve={"x": 0.0})
    return b.build()


def test_model_units_and_time_unit():
    m = small("min")
    assert m.time_unit == "min"
    assert (m.state_units, m.input_units, m.disturbance_units, m.output_units) == (["K"], ["W"], ["K/min"], ["degC"])
    assert m.unit("k") == "1/min" and m.unit("u") == "W"
    assert small().time_unit == "s"                     # the default


@pytest.mark.parametrize("bad", ["", " min", 3, None])
def test_bad_time_unit(bad):
    with pytest.raises(mpcgen.ModelError, match="time_unit must be a non-empty string"):
        ModelBuilder("small", time_unit=bad)


def test_units_survive_linearisation_discretisation_and_transforms():
    lin = small("min").linearize()
    assert lin.time_unit == "min" and lin.output_units == ("degC",) and lin.disturbance_units == ("K/min",)
    d = lin.discretize(0.1, "tustin")
    assert d.time_unit == "min" and d.state_units == ("K",) and d.input_units == ("W",)
    t = similarity_transform(d, [[2.0]])
    assert t.state_units == ("",) and t.output_units == ("degC",) and t.time_unit == "min"


def test_cstr_runs_in_minutes():
    m = mpcgen.load_model(MODELS / "cstr.py")
    assert m.time_unit == "min" and m.output_units == ["K"] and m.input_units == ["K"]
    assert m.linearize().discretize(0.05).time_unit == "min"
    assert mpcgen.load_model(MODELS / "quadruple_tank.py").time_unit == "s"
