"""The README's Python example and its opening commands are kept true."""

import re

from conftest import REPO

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
    first = re.search(r"```bash\n(.*?)```", README, re.S).group(1).strip().splitlines()
    assert len(first) == 2
    assert first[0].startswith("pip install -e .") and "intentdemo run configs/" in first[0]
    assert (REPO / first[0].split("intentdemo run ")[1].split()[0]).is_file()
    ci = (REPO / ".ci" / "run").read_text()
    assert first[1].split("&& ")[1] in ci       # CI runs the README's test command
