"""The package metadata of pyproject.toml: keywords, classifiers and no placeholder addresses."""

import re
import tomllib

from conftest import ROOT

#: The trove classifier prefixes mpcgen may use (the full list is pypi.org/classifiers).
_KNOWN = ("Development Status :: ", "Intended Audience :: ", "License :: OSI Approved :: ", "Operating System :: ",
          "Programming Language :: ", "Topic :: ", "Environment :: ")


def _project():
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def test_the_package_has_keywords_and_classifiers():
    p = _project()
    assert len(p["keywords"]) >= 5 and "model predictive control" in p["keywords"]
    cls = p["classifiers"]
    assert len(cls) == len(set(cls)) >= 8 and all(c.startswith(_KNOWN) for c in cls), cls
    assert "License :: OSI Approved :: MIT License" in cls and "MIT License" in (ROOT / "LICENSE").read_text()
    py = re.search(r">=\s*3\.(\d+)", p["requires-python"]).group(1)
    assert f"Programming Language :: Python :: 3.{py}" in cls


def test_no_placeholder_urls():
    for url in _project().get("urls", {}).values():
        assert url.startswith("https://") and not re.search(r"example\.|OWNER|USER|TODO|xxx", url), url
