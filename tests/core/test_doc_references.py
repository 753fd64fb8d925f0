"""The repository explains itself: every document the code and docs cite is in it, and so is every section cited.

Code cites the method as ``method.md §10`` and the contracts as ``design.md §3``; both live in ``docs/``. A
reference to a document the repository does not hold (for example one outside the clone) or to a section that
document does not have fails here.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
CITED = re.compile(r"\b([A-Za-z][\w-]*\.md)\s*(?:§\s*(\d+(?:\.\d+)?))?")
SECTION = re.compile(r"^#{2,3}\s+(\d+(?:\.\d+)?)[.\s]", re.M)
OUTSIDE = re.compile(r"\.\./shared|shared/docs|shared/paper")


def tracked_texts() -> list[Path]:
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    keep = (".py", ".js", ".md", ".html", ".json", ".sh", ".toml", ".css")
    return [ROOT / p for p in out if p.endswith(keep) and "node_modules" not in p and (ROOT / p).is_file()]


def resolve(name: str, where: Path) -> Path | None:
    """The file a citation ``name`` found in ``where`` means: beside it, in docs/, or at the root."""
    for base in (where.parent, DOCS, ROOT):
        if (base / name).is_file():
            return base / name
    hits = [p for p in ROOT.rglob(name) if "node_modules" not in p.parts]
    return hits[0] if len(hits) == 1 else None


def sections(doc: Path) -> set[str]:
    found = set(SECTION.findall(doc.read_text()))
    return found | {s.split(".")[0] for s in found}


def citations() -> list[tuple[Path, str, str | None]]:
    out = []
    for path in tracked_texts():
        for m in CITED.finditer(path.read_text(errors="replace")):
            out.append((path, m.group(1), m.group(2)))
    return out


def test_no_reference_leaves_the_repository():
    here = Path(__file__).resolve()
    bad = [
        str(p.relative_to(ROOT))
        for p in tracked_texts()
        if p.resolve() != here and OUTSIDE.search(p.read_text(errors="replace"))
    ]
    assert not bad, f"these files point outside the repository: {bad}"


def test_every_cited_document_and_section_exists():
    missing = []
    for path, name, sec in citations():
        doc = resolve(name, path)
        if doc is None:
            missing.append(f"{path.relative_to(ROOT)}: {name}")
        elif sec is not None and sec.rstrip(".") not in sections(doc):
            missing.append(f"{path.relative_to(ROOT)}: {name} §{sec}")
    assert not missing, "cited but not in the repository:\n" + "\n".join(sorted(set(missing)))


@pytest.mark.parametrize("doc", ["method.md", "design.md"])
def test_the_cited_documents_are_the_projects_own(doc):
    """docs/method.md and docs/design.md exist, and method.md covers every equation the code implements."""
    text = (DOCS / doc).read_text()
    assert len(text) > 2000
    if doc == "method.md":
        eqs = {int(n) for n in re.findall(r"eqs?\. \((\d+)\)", text)}
        assert set(range(1, 33)) <= eqs | {
            n for m in re.finditer(r"\((\d+)\)-\((\d+)\)", text) for n in range(int(m.group(1)), int(m.group(2)) + 1)
        }
