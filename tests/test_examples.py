"""Every teaching example runs headless as a script and writes its figure, and is a page of the
documentation site's gallery (docs/conf.py: sphinx-gallery executes it when the site is built)."""

import ast
import os
import re
import subprocess
import sys

import pytest

from conftest import REPO

EXAMPLES = sorted((REPO / "examples").rglob("[0-9][0-9]_*.py"))


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs_and_writes_its_figure(path, tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, str(path)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    figure = tmp_path / f"{path.stem}.png"
    assert figure.is_file() and figure.stat().st_size > 5000


def gallery_topics() -> list[str]:
    conf = (REPO / "docs" / "conf.py").read_text()
    return ast.literal_eval(re.search(r"^TOPICS = (\[.*?\])", conf, re.M | re.S).group(1))


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_is_a_gallery_page(path):
    """The gallery's format (examples/README.txt): in a topic folder that docs/conf.py lists and
    whose README.txt titles it; a top docstring whose first line is the title, underlined with
    '='; text blocks as '# %%' followed by '#' comment lines (reST, not Markdown cells)."""
    where = path.relative_to(REPO)
    topic = path.parent
    assert topic.parent == REPO / "examples", f"{where}: put it in a topic folder of examples/"
    assert topic.name in gallery_topics(), f"{where}: add '{topic.name}' to TOPICS in docs/conf.py"
    assert (topic / "README.txt").is_file(), f"{where}: {topic.name}/ needs a README.txt (title)"
    source = path.read_text()
    doc = ast.get_docstring(ast.parse(source), clean=False)
    assert doc, f"{where}: no top docstring (the page's title and text)"
    title, underline = doc.strip("\n").splitlines()[:2]
    assert re.fullmatch(r"=+", underline) and len(underline) >= len(title), \
        f"{where}: the docstring must start with the title underlined by '=' (got {title!r})"
    assert "# %% [markdown]" not in source, \
        f"{where}: Markdown cells do not render: write text blocks as '# %%' + '#' comment lines"


def test_every_topic_folder_holds_examples():
    for topic in gallery_topics():
        folder = REPO / "examples" / topic
        if folder.is_dir():
            assert list(folder.glob("[0-9][0-9]_*.py")), f"examples/{topic}/ has no example"
