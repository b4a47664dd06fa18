#!/usr/bin/env python3
"""Checks that every relative link of the README, the user guide and the other Markdown
documents resolves: the file exists in the repository and, for a link into a Markdown file with
an anchor, the anchor is one of its headings (GitHub's slugs). External links are not fetched."""

import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", ROOT / "examples" / "README.md", ROOT / "interfaces" / "PROTOCOL.md",
        ROOT / "docs" / "ARCHITECTURE.md", *sorted((ROOT / "docs" / "guide" / "src").glob("*.md"))]
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def slug(heading: str) -> str:
    s = heading.strip().lower()
    s = re.sub(r"[^\w\- ]", "", s)
    return s.replace(" ", "-")


def anchors(path: pathlib.Path) -> set:
    out, fence = set(), False
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("```"):
            fence = not fence
        m = re.match(r"^#+ (.*)", line)
        if m and not fence:
            out.add(slug(m.group(1)))
    return out


def links(path: pathlib.Path):
    fence = False
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if line.startswith("```"):
            fence = not fence
            continue
        if fence:
            continue
        # inline code spans are not links
        for m in LINK.finditer(re.sub(r"`[^`]*`", "", line)):
            yield n, m.group(1)


def main() -> int:
    bad = []
    count = 0
    for doc in DOCS:
        for n, target in links(doc):
            if re.match(r"^[a-z]+:", target):
                continue
            count += 1
            file, _, anchor = target.partition("#")
            dest = (doc.parent / file).resolve() if file else doc
            where = f"{doc.relative_to(ROOT)}:{n}: {target}"
            if not dest.exists():
                bad.append(f"{where}: no such file")
            elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
                bad.append(f"{where}: no heading #{anchor} in {dest.relative_to(ROOT)}")
    for b in bad:
        print(b)
    print(f"{count} relative links in {len(DOCS)} documents, {len(bad)} broken")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
