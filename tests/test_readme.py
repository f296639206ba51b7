"""The README's Python example and its opening commands are kept true."""

import re

from conftest import REPO
from intentdemo.io.catalog import shipped_configs

README = (REPO / "README.md").read_text()


def test_readme_python_examples_run(tmp_path, monkeypatch):
    section = re.search(r"## Python API\n(.*?)\n## ", README, re.S).group(1)
    one_call, steps = re.findall(r"```python\n(.*?)```", section, re.S)[:2]
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(one_call, "README.md", "exec"), namespace)
    res = namespace["res"]
    assert res.config.rho2 == 8 and res.config.noise.seed == 3
    assert (tmp_path / "runs" / "h2_rho8" / "results.json").is_file()
    exec(compile(steps, "README.md", "exec"), namespace)
    active, passive = namespace["active"], namespace["passive"]
    assert active.means.shape == passive.means.shape == (61, 1, 1)


def test_readme_opens_with_the_two_fresh_machine_commands():
    """The first command names a shipped config by its name: true in a checkout and for a wheel
    user in any folder; CI runs it from the installed wheel outside the checkout, and the
    README's test command in the checkout."""
    first = re.search(r"```bash\n(.*?)```", README, re.S).group(1).strip().splitlines()
    assert len(first) == 2
    assert first[0].startswith("pip install -e .")
    run = first[0].split("&& ")[1]
    name = run.split("intentdemo run ")[1].split()[0]
    assert name in shipped_configs() and (REPO / "configs" / f"{name}.yaml").is_file()
    ci = (REPO / ".ci" / "run").read_text()
    assert run in ci.split("# -- the installed wheel")[1]       # from the wheel, in an empty folder
    assert first[1].split("&& ")[1] in ci       # CI runs the README's test command


def test_every_shown_command_names_a_shipped_config_by_its_name():
    """Commands shown to users (README, docs, the configs' '# Run:' lines, --help) use the
    shipped-name form; a path under configs/ appears only where the text is about the checkout."""
    texts = {p: p.read_text() for p in [REPO / "README.md", *REPO.glob("docs/*.md"), *REPO.glob("configs/*.yaml")]}
    from intentdemo.cli import parser
    texts["--help"] = parser().format_help()
    for where, text in texts.items():
        for command in re.findall(r"intentdemo (?:run|sweep|compare|fit|init) (\S+)", text):
            assert not command.startswith("configs/"), (where, command)
    for path in REPO.glob("configs/*.yaml"):
        for line in path.read_text().splitlines():
            if line.startswith("# Run: intentdemo"):
                assert line.split()[4] == path.stem, (path.name, line)
