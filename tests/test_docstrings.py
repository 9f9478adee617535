"""Every public name of every mpcgen module has a docstring (numpydoc style)."""

import importlib
import inspect
import pkgutil

import pytest

import mpcgen

#: every module of the package, found by walking it (python-control's docstring test does the same)
MODULES = ["mpcgen"] + sorted(m.name for m in pkgutil.walk_packages(mpcgen.__path__, "mpcgen.")
                              if not m.name.endswith("__main__"))


def test_the_module_list_is_the_package():
    assert len(MODULES) > 90 and "mpcgen.control.base" in MODULES and "mpcgen.native.compile" in MODULES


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
