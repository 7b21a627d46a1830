"""The README as the entry point: short, its set-up commands the ones CI runs, its links alive, no tuning
knobs; the CHANGELOG has a section for the version that `warplane --version` prints, which is
pyproject.toml's."""

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import warplane

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _pyproject_version():
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]


def test_readme_is_short_and_its_setup_commands_are_what_ci_runs():
    assert len(README.splitlines()) <= 300
    ci = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()
          if line.strip().startswith("python3 ")]
    first_block = re.search(r"## Set up and run\n.*?```bash\n(.*?)```", README, re.S).group(1)
    commands = [line.split("#")[0].strip() for line in first_block.splitlines() if line.strip()]
    assert commands == ci == ['python3 -m pip install -e ".[test,docs,dask,live]"', "python3 -m pytest"]
    assert "```bash\nwarplane run " in README, "the main job, warplane run, is not shown as a command"
    assert 'python -m pytest -m "not slow"' in README and '".[test]"' in README


def test_readme_names_no_tuning_knob_and_its_links_exist():
    assert "WARPLANE_" not in README
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", README)
    local = [link for link in links if not re.match(r"[a-z]+://", link)]
    assert len(local) >= 8
    missing = [link for link in local if not (ROOT / link).exists()]
    assert not missing, f"README links to missing files: {missing}"
    for page in ("docs/cli.md", "docs/model.md", "docs/reproduction.md", "docs/performance.md", "CHANGELOG.md"):
        assert page in local, f"the README does not link {page}"


def test_version_is_pyprojects_and_the_cli_prints_it():
    assert warplane.__version__ == _pyproject_version()
    proc = subprocess.run([sys.executable, "-m", "warplane", "--version"], capture_output=True, text=True,
                          timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip() == f"warplane {warplane.__version__}"


def test_changelog_has_a_section_for_this_version_in_keep_a_changelog_form():
    text = (ROOT / "CHANGELOG.md").read_text()
    versions = re.findall(r"^## \[(\d+\.\d+\.\d+)\] - (\d{4}-\d\d-\d\d|unreleased)$", text, re.M)
    assert versions, "no '## [X.Y.Z] - YYYY-MM-DD' sections"
    assert versions[0][0] == warplane.__version__, "the newest CHANGELOG section is not this version"
    numbers = [tuple(map(int, v.split("."))) for v, _ in versions]
    assert numbers == sorted(numbers, reverse=True) and len(set(numbers)) == len(numbers)
    sections = set(re.findall(r"^### (\w+)$", text, re.M))
    assert sections <= {"Added", "Changed", "Deprecated", "Removed", "Fixed", "Security"}, sections
