"""Build hook: a wheel ships the examples under ``mpcgen/examples/`` (see ``mpcgen/shipped.py``).

The repository's ``models/``, ``problems/`` and the bench's ``mpcgen/bench/problems/`` stay the one copy
in git; ``build_py`` copies the files of ``mpcgen.shipped.EXAMPLE_PATTERNS`` into the built package,
laid out as in the repository.  An editable install reads them from the repository instead.  Everything
else is configured in ``pyproject.toml``.
"""

import glob
import importlib.util
import os

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = os.path.dirname(os.path.abspath(__file__))


def _patterns():
    spec = importlib.util.spec_from_file_location("_mpcgen_shipped", os.path.join(HERE, "mpcgen", "shipped.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.EXAMPLE_PATTERNS


class BuildPyWithExamples(build_py):
    """``build_py`` that also copies the shipped examples into ``mpcgen/examples/``."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return
        dest = os.path.join(self.build_lib, "mpcgen", "examples")
        for pattern in _patterns():
            for src in sorted(glob.glob(os.path.join(HERE, pattern))):
                if not os.path.isfile(src):
                    continue
                rel = os.path.relpath(src, HERE)
                target = os.path.join(dest, rel)
                self.mkpath(os.path.dirname(target))
                self.copy_file(src, target)


setup(cmdclass={"build_py": BuildPyWithExamples})
