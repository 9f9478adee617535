"""Loading model files: ``models/NAME.py`` defines ``make_model(**params) -> Model``.

:func:`load_model` imports the file under a private module name, calls the
factory (``FILE.py:FUNCTION`` names another one) with the parameter
overrides, and turns every mistake into one :class:`~mpcgen.errors.ModelLoadError`
or :class:`~mpcgen.errors.ParameterError` that names the file.
:func:`parse_assignments` reads the ``NAME=VALUE`` options of the command line.
"""

from __future__ import annotations

import importlib.util
import inspect
import math
import re
from pathlib import Path

import numpy as np

from ..errors import ModelError, ModelLoadError, ParameterError
from ..names import NAME_RE
from .model import Model

__all__ = ["load_model", "parse_assignments"]


def load_model(path, **params):
    """Import a model file and build its model.

    Parameters
    ----------
    path : str or pathlib.Path
        A Python file that defines ``make_model(**params) -> Model``; write
        ``file.py:other_function`` to use another factory in the same file.
    **params
        Parameter overrides passed to ``make_model``.

    Returns
    -------
    Model

    Raises
    ------
    ModelLoadError
        The file is missing, cannot be imported, has no ``make_model``, or
        ``make_model`` raised or returned something else than a Model.
    ParameterError
        A parameter name that ``make_model`` does not take, or a value that is
        not a finite number.
    ModelError
        The model itself is inconsistent (see :class:`Model`).
    """
    factory = "make_model"
    text = str(path)
    if ":" in text and not Path(text).is_file():
        text, factory = text.rsplit(":", 1)
        if not factory.isidentifier():
            raise ModelLoadError(f"{path}: {factory!r} after ':' is not a function name")
    path = Path(text)
    where = str(path)
    if not path.is_file():
        raise ModelLoadError(f"{where}: model file not found")
    if path.suffix != ".py":
        raise ModelLoadError(f"{where}: a model file must be a Python file (.py)")
    mod_name = f"mpcgen_model_{re.sub(r'[^A-Za-z0-9_]', '_', path.stem)}_{abs(hash(str(path.resolve())))}"
    spec = importlib.util.spec_from_file_location(mod_name, path)
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except SystemExit as exc:
        raise ModelLoadError(f"{where}: importing the model file called sys.exit({exc.code!r}); a model file "
                             "defines make_model and must not exit") from None
    except Exception as exc:  # the user's file: report whatever it raised, in one line
        raise ModelLoadError(f"{where}: importing the model file failed: {type(exc).__name__}: {exc}") from exc
    make = getattr(module, factory, None)
    if make is None or not callable(make):
        raise ModelLoadError(f"{where}: the file does not define a function {factory}(**params)")
    sig = inspect.signature(make)
    takes_any = any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())
    if not takes_any:
        known = [n for n, p in sig.parameters.items() if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
        unknown = [n for n in params if n not in known]
        if unknown:
            raise ParameterError(
                f"{where}: unknown parameter {unknown[0]!r}; {factory} takes: {', '.join(known) or 'nothing'}"
            )
    for n, v in params.items():
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise ParameterError(f"{where}: parameter {n} must be a number, got {v!r}")
        if not math.isfinite(float(v)):
            raise ParameterError(f"{where}: parameter {n} = {v!r} is not finite")
    try:
        model = make(**params)
    except ModelError as exc:
        raise type(exc)(f"{where}: {exc}") from exc
    except SystemExit as exc:
        raise ModelLoadError(f"{where}: {factory} called sys.exit({exc.code!r}); it must return a Model") from None
    except Exception as exc:
        raise ModelLoadError(f"{where}: {factory} raised {type(exc).__name__}: {exc}") from exc
    if not isinstance(model, Model):
        raise ModelLoadError(f"{where}: {factory} returned {type(model).__name__}, expected mpcgen.Model")
    model.source = where
    if not model.doc:
        model.doc = module.__doc__ or ""
    return model


def parse_assignments(items, what):
    """Parse ``NAME=VALUE`` strings (from the command line) into a dict.

    Values are floats, or names (kept as strings, e.g. a parameter name).

    Parameters
    ----------
    items : iterable of str
        The ``NAME=VALUE`` strings.
    what : str
        The option they came from, for error messages.
    """
    out = {}
    for item in items:
        if "=" not in item:
            raise ParameterError(f"{what} {item!r}: expected NAME=VALUE")
        name, value = item.split("=", 1)
        name = name.strip()
        value = value.strip()
        try:
            num = float(value)
        except ValueError:
            if NAME_RE.match(value):
                out[name] = value
                continue
            raise ParameterError(f"{what} {item!r}: {value!r} is not a number or a parameter name") from None
        if not math.isfinite(num):
            raise ParameterError(f"{what} {item!r}: value is not finite")
        out[name] = num
    return out
