"""MkDocs hook: pages whose text lives outside ``docs/``.

The home page is the README and the benchmarks page is ``benchmarks/RESULTS.md``, so
each has one source; their links, written for the repository's tree, are rewritten
to the site's pages here.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

#: site page -> the repository file that holds its text
SOURCES = {"index.md": "README.md", "benchmarks.md": "benchmarks/RESULTS.md"}

#: (pattern, replacement) for link targets written relative to the repository root
_LINKS = [
    (re.compile(r"\]\(docs/"), "]("),
    (re.compile(r"\]\(benchmarks/RESULTS\.md"), "](benchmarks.md"),
    (re.compile(r"\]\(examples/(\d\d_[a-z0-9_]+)\.py\)"), r"](guides/\1.md)"),
]


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """Replace a placeholder page by its repository file, links rewritten."""
    source = SOURCES.get(page.file.src_uri)
    if source is None:
        return markdown
    text = (Path(config.config_file_path).parent / source).read_text(encoding="utf-8")
    for pattern, repl in _LINKS:
        text = pattern.sub(repl, text)
    return text
