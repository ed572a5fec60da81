"""Print the requirements of hintrl's extras, read from pyproject.toml alone.

The images install these before the code is copied in, so a code change rebuilds only the
last layer:  python docker/requirements.py server llm > requirements.txt
"""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

_SELF = re.compile(r"^hintrl\[(?P<extras>[^\]]+)\]$")


def requirements(pyproject: Path, extras: list[str]) -> list[str]:
    project = tomllib.loads(pyproject.read_text())["project"]
    optional: dict[str, list[str]] = project.get("optional-dependencies", {})
    out: list[str] = list(project["dependencies"])
    todo, seen = list(extras), set()
    while todo:
        extra = todo.pop()
        if extra in seen:
            continue
        if extra not in optional:
            raise SystemExit(f"no extra {extra!r} in {pyproject}; known: {sorted(optional)}")
        seen.add(extra)
        for requirement in optional[extra]:
            nested = _SELF.match(requirement.replace(" ", ""))
            if nested:
                todo.extend(nested["extras"].split(","))
            elif requirement not in out:
                out.append(requirement)
    return out


if __name__ == "__main__":
    root = Path(__file__).resolve().parents[1]
    print("\n".join(requirements(root / "pyproject.toml", sys.argv[1:])))
