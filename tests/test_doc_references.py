"""What the project points to exists: every metric the code logs and every benchmark is
documented, every docs page the code names is in the repository and in the site."""

import re
from pathlib import Path

import yaml

from mammrl.bench import BENCHMARKS

ROOT = Path(__file__).resolve().parent.parent
METRIC = re.compile(r"""["']((?:train|eval|loss|time)/[a-z0-9_]+)["']""")


def _sources() -> list[Path]:
    files = [*(ROOT / "mammrl").rglob("*.py"), *(ROOT / "conf").rglob("*.yaml"), ROOT / "README.md"]
    return [p for p in files if p.is_file()]


def _nav_pages(nav) -> list[str]:
    out = []
    for item in nav:
        for value in item.values() if isinstance(item, dict) else [item]:
            out += _nav_pages(value) if isinstance(value, list) else [value]
    return out


def test_every_logged_metric_is_in_docs_metrics_and_the_readme():
    logged = {m for p in (ROOT / "mammrl").rglob("*.py") for m in METRIC.findall(p.read_text())}
    assert {"eval/time_s", "train/success_ratio", "loss/actor", "time/fps"} <= logged  # the scan works
    docs, readme = (ROOT / "docs" / "metrics.md").read_text(), (ROOT / "README.md").read_text()
    assert sorted(m for m in logged if f"`{m}`" not in docs) == []
    assert sorted(m for m in logged if f"`{m}`" not in readme) == []


def test_every_benchmark_is_in_the_readme():
    readme = (ROOT / "README.md").read_text()
    assert sorted(b for b in BENCHMARKS if f"python -m mammrl.bench {b}" not in readme) == []


def test_docs_pages_named_by_the_project_exist_and_are_in_the_site():
    named = {
        (str(p.relative_to(ROOT)), page)
        for p in _sources()
        for page in re.findall(r"docs/([A-Za-z0-9_/.-]+\.md)", p.read_text())
    }
    assert {page for _, page in named} >= {"metrics.md", "scene.md"}
    nav = set(_nav_pages(yaml.safe_load((ROOT / "mkdocs.yml").read_text())["nav"]))
    assert sorted((src, page) for src, page in named if not (ROOT / "docs" / page).is_file()) == []
    assert sorted(page for _, page in named if page not in nav) == []


def test_nothing_refers_to_files_outside_the_repository():
    outside = "shared/" + "scene-reference"
    files = [*_sources(), *(ROOT / "tests").rglob("*.py"), *(ROOT / "docs").rglob("*.md")]
    assert sorted(str(p.relative_to(ROOT)) for p in files if outside in p.read_text()) == []
