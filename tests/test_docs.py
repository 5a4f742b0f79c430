"""The docs as a user meets them: pages short enough to read, links that resolve, no word of how the work was
organised."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted((ROOT / "docs").glob("*.md"))
TEXT = [ROOT / "README.md", ROOT / "CHANGELOG.md", *PAGES]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_page_is_under_250_lines(page: Path) -> None:
    assert len(page.read_text().splitlines()) < 250


def test_no_numbered_sessions_or_issues_anywhere() -> None:
    pattern = re.compile(r"\b(session|issue) #?\d+", re.IGNORECASE)
    files = [p for p in ROOT.rglob("*") if p.suffix in (".md", ".py", ".yaml", ".toml") and p.is_file()]
    files = [p for p in files if not {".venv", ".git", "runs"} & set(p.relative_to(ROOT).parts)]
    hits = [f"{p.relative_to(ROOT)}: {m.group(0)}" for p in files for m in pattern.finditer(p.read_text())]
    assert not hits, hits


@pytest.mark.parametrize("doc", TEXT, ids=lambda p: p.name)
def test_relative_links_resolve(doc: Path) -> None:
    missing = []
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", doc.read_text()):
        if "://" in target or target.startswith("../shared"):
            continue  # the web, and the data beside the repository
        if not (doc.parent / target).resolve().exists():
            missing.append(target)
    assert not missing, missing


def test_the_changelog_has_dated_versions_and_the_package_is_the_latest() -> None:
    versions = re.findall(r"^## \[(\d+\.\d+\.\d+)\] - \d{4}-\d{2}-\d{2}$", (ROOT / "CHANGELOG.md").read_text(), re.M)
    import sarbot

    assert versions and versions[0] == sarbot.__version__
    assert f'version = "{sarbot.__version__}"' in (ROOT / "pyproject.toml").read_text()
