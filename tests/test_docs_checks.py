"""The documentation site's own rules (docs/_ext/site_checks.py) fail a build that breaks them: a
public name without a docstring, a field without its #: comment, a reference that resolves
nowhere; and they resolve what the docstrings mean (``ILQProblem`` without its module, ``.name``
as a relative import would, numpy as text, |x| as text, not a substitution)."""

import os
import subprocess
import sys
import textwrap

import pytest

from conftest import REPO

pytest.importorskip("sphinx")

PROBE = '''
"""A module the site's checks are tried on."""
from dataclasses import dataclass

__all__ = ["documented", "Thing"]


def documented(x):
    """|x| of a :class:`Thing` (see :func:`.helper`), a :class:`numpy.ndarray`."""


def undocumented(x):
    pass


def broken():
    """Points at :func:`nowhere_at_all`."""


def helper():
    """A helper."""


@dataclass
class Thing:
    """A thing."""

    size: int   #: its size
    colour: str
'''


def build(tmp_path, public: list[str]):
    (tmp_path / "intentdemo_probe.py").write_text(PROBE)
    src = tmp_path / "src"
    (src / "api").mkdir(parents=True)
    (src / "conf.py").write_text(textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(REPO / "docs" / "_ext")!r})
        extensions = ["sphinx.ext.autodoc", "site_checks"]
        nitpicky = True
        autodoc_default_options = {{"members": True, "undoc-members": True,
                                   "ignore-module-all": True}}
        site_public_package = "intentdemo_probe"
        """))
    (src / "index.rst").write_text("Probe\n=====\n\n.. toctree::\n\n   api/index\n\n"
                                   ".. automodule:: intentdemo_probe\n")
    listed = "".join(f"   ~intentdemo_probe.{n}\n" for n in public)
    (src / "api" / "index.rst").write_text("API\n===\n\n..\n" + listed)
    env = dict(os.environ, PYTHONPATH=f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-b", "html", "-q", "-W", "--keep-going",
                           "-E", str(src), str(tmp_path / "html")], env=env,
                          capture_output=True, text=True, timeout=300)
    return proc.returncode, [line for line in proc.stderr.splitlines() if "WARNING" in line or
                             "ERROR" in line]


def test_every_rule_fails_the_build_and_nothing_else_does(tmp_path):
    code, warnings = build(tmp_path, ["documented", "undocumented", "Thing"])
    assert code != 0
    assert any("intentdemo_probe.undocumented is public API" in w for w in warnings), warnings
    assert any("intentdemo_probe.Thing.colour is public API" in w and "#: comment" in w
               for w in warnings), warnings
    assert any("reference target not found: nowhere_at_all" in w for w in warnings), warnings
    assert len(warnings) == 3, warnings     # Thing, .helper, numpy and |x| raised nothing


def test_names_outside_the_public_api_need_no_docstring_but_exports_are_listed(tmp_path):
    code, warnings = build(tmp_path, ["documented"])
    assert [w for w in warnings if "public API" in w] == []
    assert any("intentdemo_probe.Thing (intentdemo_probe.Thing) is exported but not listed" in w
               for w in warnings), warnings
    assert len(warnings) == 2 and any("nowhere_at_all" in w for w in warnings), warnings
