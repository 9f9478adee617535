"""Helpers shared by the reproduction modules: the shipped problems, models and their runs."""

from __future__ import annotations

import json
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path

from ...shipped import examples_root

__all__ = ["ROOT", "problem", "built", "run", "model", "perturbed"]

#: The shipped examples' folder: models/ and problems/ live here (the repository, or ``mpcgen/examples/`` of
#: an installed wheel; :func:`mpcgen.shipped.examples_root`).
ROOT = examples_root()


def problem(name, controller=None, simulation=None, params=None):
    """A shipped problem file, optionally with fields of its controller, simulation or model params replaced.

    Parameters
    ----------
    name : str
        File name under ``problems/``.
    controller, simulation : dict, optional
        Fields to replace in ``[controller]`` / ``[simulation]``.
    params : dict, optional
        Model parameters to override (``[model] params``).

    Returns
    -------
    Problem
        Its ``path`` is that of the shipped file (relative paths resolve as there).
    """
    from ..problem import load_problem

    prob = load_problem(ROOT / "problems" / name)
    upd = {}
    factors = _PERTURBATION.get(Path(prob.model.path).name.split(":")[0])
    if factors:
        base = {**_defaults(Path(prob.model.path).name), **prob.model.params}
        params = {**{k: base[k] * f for k, f in factors.items() if k in base}, **dict(params or {})}
    if controller:
        upd["controller"] = prob.controller.model_copy(update=dict(controller))
    if simulation:
        upd["simulation"] = prob.simulation.model_copy(update=dict(simulation))
    if params:
        upd["model"] = prob.model.model_copy(update={"params": {**prob.model.params, **dict(params)}})
    return prob.model_copy(update=upd) if upd else prob


def _key(d):
    return json.dumps(d, sort_keys=True)


@lru_cache(maxsize=None)
def _built(name, controller, simulation, params):
    from ..problem import build

    prob = problem(name, json.loads(controller), json.loads(simulation), json.loads(params))
    return build(prob, ROOT / "problems" / name)


@lru_cache(maxsize=None)
def _run(name, controller, simulation, params):
    from ..scenario import run_problem

    return run_problem(_built(name, controller, simulation, params))


def built(name, controller=None, simulation=None, params=None):
    """:func:`mpcgen.app.problem.build` of :func:`problem` (cached: the same arguments give the same object)."""
    return _built(name, _key(controller), _key(simulation), _key(params))


def run(name, controller=None, simulation=None, params=None):
    """:func:`mpcgen.app.scenario.run_problem` of :func:`built` (cached)."""
    return _run(name, _key(controller), _key(simulation), _key(params))


@lru_cache(maxsize=None)
def _model(path, params):
    from ...plant.loader import load_model

    return load_model(ROOT / "models" / path, **dict(params))


def model(path, **params):
    """A shipped model (``models/<path>``, optionally ``file.py:factory``) with parameter overrides (cached)."""
    factors = _PERTURBATION.get(path.split(":")[0], {})
    if factors:
        base = _defaults(path)
        params = {**{k: base[k] * f for k, f in factors.items() if k in base}, **params}
    return _model(path, tuple(sorted(params.items())))


@lru_cache(maxsize=None)
def _defaults(path):
    from ...plant.loader import load_model

    return dict(load_model(ROOT / "models" / path).parameter_values)


#: Model parameters scaled in every problem and model of the table while :func:`perturbed` is active:
#: ``{model file name: {parameter: factor}}``.
_PERTURBATION = {}


def _clear_caches():
    for f in (_built, _run, _model):
        f.cache_clear()


@contextmanager
def perturbed(model_file, **factors):
    """Run the table's rows with parameters of one shipped model scaled (the sensitivity of the table).

    Every :func:`problem`, :func:`built`, :func:`run` and :func:`model` of that model file sees the
    parameter (the problem file's value or the model's default) times its factor; explicit overrides
    of a row (a reading's R, say) still win.  The caches are cleared on entry and exit.

    Parameters
    ----------
    model_file : str
        File name under ``models/`` (``"maglev.py"``).
    **factors : float
        The parameters to scale and their factors (``R=1.05``).
    """
    _PERTURBATION[model_file] = dict(factors)
    _clear_caches()
    try:
        yield
    finally:
        _PERTURBATION.pop(model_file, None)
        _clear_caches()
