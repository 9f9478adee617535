"""Every public name of every mpcgen module has a docstring (numpydoc style)."""

import importlib
import inspect

import pytest

MODULES = ["mpcgen", "mpcgen.errors", "mpcgen.plant.model", "mpcgen.plant.equilibrium", "mpcgen.plant.linearize",
           "mpcgen.plant.symbolic", "mpcgen.plant.lti", "mpcgen.plant.prediction", "mpcgen.control", "mpcgen.control.ogpc",
           "mpcgen.control.clarke", "mpcgen.control.frequency",
           "mpcgen.control.strong_stability", "mpcgen.control.rls", "mpcgen.control.constrained",
           "mpcgen.control.constrained_clarke", "mpcgen.control.mpc", "mpcgen.qp.dense", "mpcgen.qp.backends", "mpcgen.app.sim", "mpcgen.app.metrics",
           "mpcgen.app.problem", "mpcgen.app.scenario", "mpcgen.output", "mpcgen.app.plots", "mpcgen.cli",
           "mpcgen.codegen", "mpcgen.codegen.ir", "mpcgen.codegen.ir_polynomial", "mpcgen.codegen.emit", "mpcgen.compiled", "mpcgen.app.reproduce", "mpcgen.app.study", "mpcgen.app.study.figures", "mpcgen.qp", "mpcgen.qp.solver"]
MODULES += ["mpcgen.bench", "mpcgen.bench.rows", "mpcgen.bench.machine", "mpcgen.bench.native",
            "mpcgen.bench.sequences", "mpcgen.bench.python_backends", "mpcgen.bench.osqp_codegen",
            "mpcgen.bench.c_driver", "mpcgen.bench.callgrind", "mpcgen.bench.qemu_cost", "mpcgen.bench.scaling",
            "mpcgen.bench.targets", "mpcgen.bench.report", "mpcgen.bench.suite", "mpcgen.bench.footprint",
            "mpcgen.bench.box_c", "mpcgen.codegen.box_data"]


@pytest.mark.parametrize("name", MODULES)
def test_public_names_documented(name):
    mod = importlib.import_module(name)
    assert (mod.__doc__ or "").strip(), f"{name} has no module docstring"
    for attr in getattr(mod, "__all__", []):
        obj = getattr(mod, attr)
        if inspect.isclass(obj) or inspect.isfunction(obj):
            assert (obj.__doc__ or "").strip(), f"{name}.{attr} has no docstring"
            if inspect.isclass(obj):
                for meth_name, meth in vars(obj).items():
                    if inspect.isfunction(meth) and not meth_name.startswith("_"):
                        assert (meth.__doc__ or "").strip(), f"{name}.{attr}.{meth_name} has no docstring"
