"""The site's own rules, as Sphinx warnings (errors under ``-W``), and how it reads what the
docstrings write.

* A cross-reference resolves inside the package: a docstring's ``:func:`run``` is its own
  module's (or class's) ``run`` if there is one, ``:mod:`.result``` also what a relative import
  would find (the nearest enclosing package first), ``:class:`ILQProblem``` else the one package
  object of that name (as ``.ILQProblem`` would); a reference to the standard library, numpy, scipy, CasADi or matplotlib stays text (no
  intersphinx offline), and so does one to a private name (``_execute``: no entry by design).
  Anything else is a broken reference.
* A public name (docs/api/index.rst, with every method, property and field of a class listed
  there) has a docstring; a dataclass field, its ``#:`` comment.
* Every name ``import intentdemo`` exports is listed in docs/api/index.rst.
* docs/yaml_reference.md holds the table the config dataclasses generate.
* A page of docs/ that index.md's user guide does not list is added at its end.
* A docstring's ``|x|`` is an absolute value, not a reST substitution; a ``mermaid`` block shows
  as its text; a class's bases are shown unless it has none but ``object``.
"""

from __future__ import annotations

import builtins
import importlib
import inspect
import re
import sys
from pathlib import Path

from pygments.lexers.special import TextLexer
from sphinx import addnodes
from sphinx.highlighting import lexers
from sphinx.util import logging

logger = logging.getLogger("intentdemo.site_checks")

#: Top-level names whose references stay text: outside packages and the names their
#: annotations are written with.
EXTERNAL = set(sys.stdlib_module_names) | set(dir(builtins)) | {
    "np", "numpy", "scipy", "casadi", "ca", "matplotlib", "plt", "yaml", "distributed", "dask",
    "Path", "Any", "Callable", "Iterable", "Iterator", "Mapping", "Sequence", "Literal", "Self",
    "NDArray", "SX", "MX", "DM", "Function", "Figure", "Axes", "NoneType"}

#: The public API: the names the site's api/index.rst lists (a module stands for its members).
PUBLIC: list[str] = []


def read_public_api(app):
    """PUBLIC from the site's api/index.rst (none without one)."""
    path = Path(app.srcdir) / "api" / "index.rst"
    PUBLIC[:] = re.findall(r"^ +~(intentdemo[\w.]*)$", path.read_text(), re.M) \
        if path.is_file() else []


def is_public(name: str) -> bool:
    """A name of the public API, or a method, property or field of one."""
    return any(name == p or name.startswith(p + ".") for p in PUBLIC)


# -- cross-references --------------------------------------------------------------------------

def _lookup(name: str):
    """The object a dotted name of the package names, or None."""
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for attr in parts[cut:]:
            obj = getattr(obj, attr, None)
            if obj is None:
                return None
        return obj
    return None


def _canonical(candidate: str) -> str | None:
    """Where a module, class or function that exists is documented: a class or function under
    its own module (not where it was imported into). None for anything else (a constant or field
    cannot say where it was defined: Sphinx resolves those)."""
    obj = _lookup(candidate)
    if inspect.ismodule(obj):
        return obj.__name__
    if inspect.isclass(obj) or inspect.isroutine(obj):
        module, qualname = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
        if module and qualname and module.startswith("intentdemo") and "<" not in qualname:
            return f"{module}.{qualname}"
    return None


_REFERENCE = re.compile(r":(?:py:)?(mod|func|class|meth|attr|data|obj|exc|const):`(~?)(\.?)([\w.]+)`")


def _module_of(name: str) -> str:
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        if ".".join(parts[:cut]) in sys.modules:
            return ".".join(parts[:cut])
    return parts[0]


def absolute_references(app, what, name, obj, options, lines):
    """A docstring's references made absolute where it was written, so that they resolve wherever
    it is shown (an autosummary table too): ``:func:`run``` is the current class's or module's
    ``run`` if it has one; ``:mod:`.result``` a name of the current module, else what
    ``from .result import`` would find, the nearest enclosing package first (Sphinx would take
    any module called ``result``, and give up when there are two). A class or function is named
    where it is defined, not where it was imported. Anything else is left to Sphinx."""
    module = name if what == "module" else _module_of(name)
    scopes = [name if what in ("class", "exception") else name.rpartition(".")[0]] \
        if what not in ("module", "function", "data") and name != module else []

    def rewrite(m):
        role, tilde, dot, target = m.groups()
        prefix = module
        candidates = [f"{scope}.{target}" for scope in scopes] + [f"{module}.{target}"]
        while dot and prefix.rpartition(".")[0]:
            prefix = prefix.rpartition(".")[0]
            candidates.append(f"{prefix}.{target}")
        for candidate in candidates:
            found = _canonical(candidate)
            if found:
                title = target.rsplit(".", 1)[-1] if tilde else target
                return f":py:{role}:`{title} <{found}>`"
        return m.group(0)

    lines[:] = [_REFERENCE.sub(rewrite, line) for line in lines]


def missing_reference(app, env, node, contnode):
    """``ILQProblem`` resolves as ``.ILQProblem`` would; outside names and private ones stay
    text; anything else stays unresolved (a warning, with nitpicky)."""
    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"].lstrip("~.")
    if not node.get("refspecific"):
        fuzzy = node.deepcopy()
        fuzzy["refspecific"] = True
        found = env.get_domain("py").resolve_xref(env, node["refdoc"], app.builder,
                                                  node["reftype"], target, fuzzy, contnode)
        if found is not None:
            return found
    parts = target.split(".")
    if parts[0] in EXTERNAL or any(p.startswith("_") and not p.startswith("__") for p in parts) \
            or not re.fullmatch(r"[\w.]+", target):     # an annotation string Python never parsed
        return contnode
    return None


# -- docstrings --------------------------------------------------------------------------------

def require_docstring(app, domain, objtype, content):
    """A public name whose entry has no text of its own is a warning."""
    if domain != "py":
        return
    signature = content.parent[0]
    name = ".".join(filter(None, (signature.get("module"), signature.get("fullname"))))
    if not is_public(name) or name.rsplit(".", 1)[-1].startswith("_"):
        return
    own = [c for c in content.children if not isinstance(c, (addnodes.desc, addnodes.index))
           and not c.astext().startswith(("Bases: ", "Alias for field number"))]
    if objtype in ("class", "exception"):
        cls = _lookup(name)
        doc = (vars(cls).get("__doc__") if cls is not None else "") or ""
        own = own and not doc.startswith(name.rsplit(".", 1)[-1] + "(")  # a dataclass's signature
    if not own:
        field = " (a field: its #: comment)" if objtype == "attribute" else ""
        logger.warning(f"{name} is public API (docs/api/index.rst) and has no docstring{field}",
                       location=signature, type="intentdemo", subtype="docstring")


_PIPE = re.compile(r"(``.*?``|`[^`]*`)|\|")


def plain_pipes(app, what, name, obj, options, lines):
    """Escape a docstring's ``|`` outside literals, tables, line blocks and literal blocks: the
    docstrings write |x| for an absolute value."""
    block_indent = None
    for i, line in enumerate(lines):
        indent = len(line) - len(line.lstrip())
        if block_indent is not None:
            if not line.strip() or indent > block_indent:
                continue
            block_indent = None
        text = line.strip()
        if not (text.startswith(("| ", "+-", "+=")) or text == "|"):   # line blocks, tables
            lines[i] = _PIPE.sub(lambda m: m.group(1) or "\\|", line)
        if line.rstrip().endswith("::"):
            block_indent = indent


# -- the user guide ---------------------------------------------------------------------------

_GUIDE = re.compile(r"(```\{toctree\}\n:caption: User guide\n(?::.*\n)*\n)((?:.+\n)*?)(```)")


def complete_guide(app, docname, source):
    """index.md's user guide lists every Markdown page of docs/ (a page it does not name yet
    goes at the end, by file name)."""
    if docname != "index" or not (Path(app.srcdir) / "index.md").is_file():
        return
    match = _GUIDE.search(source[0])
    if match is None:
        logger.warning("docs/index.md has no toctree with ':caption: User guide'",
                       type="intentdemo", subtype="guide")
        return
    listed = set(match.group(2).split())
    new = sorted(p.stem for p in Path(app.srcdir).glob("*.md")
                 if p.stem != "index" and p.stem not in listed)
    source[0] = (source[0][:match.start(2)] + match.group(2) + "".join(f"{n}\n" for n in new)
                 + source[0][match.end(2):])


def reread_index(app, env, added, changed, removed):
    """A page added or removed changes the guide: index.md is read again."""
    return ["index"] if added or removed else []


# -- the public API and the YAML reference ------------------------------------------------------

def check_public_api(app):
    """Every class and function the package exports (``__all__``) is listed in api/index.rst."""
    package = importlib.import_module(app.config.site_public_package)
    for export in package.__all__:
        obj = getattr(package, export)
        if inspect.isclass(obj) or inspect.isroutine(obj):
            canonical = f"{obj.__module__}.{obj.__qualname__}"
            if canonical not in PUBLIC:
                logger.warning(f"{package.__name__}.{export} ({canonical}) is exported but not "
                               "listed in docs/api/index.rst", type="intentdemo", subtype="api")


def check_yaml_reference(app):
    """docs/yaml_reference.md holds the table ``intentdemo reference`` prints."""
    from intentdemo.experiment.config import reference_markdown
    page = Path(app.srcdir) / "yaml_reference.md"
    if page.is_file() and reference_markdown() not in page.read_text():
        logger.warning("docs/yaml_reference.md is out of date with the config dataclasses: "
                       "regenerate its table with `intentdemo reference`",
                       type="intentdemo", subtype="yaml")


def plain_bases(app, name, obj, options, bases):
    """No "Bases: object" on every class: only the bases that say something."""
    bases[:] = [b for b in bases if b is not object]


def setup(app):
    app.add_config_value("site_public_package", "intentdemo", "env")
    lexers["mermaid"] = TextLexer()     # docs/architecture.md's diagram shows as its source
    app.connect("source-read", complete_guide)
    app.connect("env-get-outdated", reread_index)
    app.connect("builder-inited", read_public_api)
    app.connect("builder-inited", check_public_api)
    app.connect("builder-inited", check_yaml_reference)
    app.connect("autodoc-process-docstring", absolute_references)
    app.connect("autodoc-process-docstring", plain_pipes)
    app.connect("object-description-transform", require_docstring)
    app.connect("autodoc-process-bases", plain_bases)
    app.connect("missing-reference", missing_reference)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
