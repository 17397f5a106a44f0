"""The project stands on its own: no pointer to notes outside it, and every number firmware_sim/params.py
takes from the firmware or Förster 2015 is in docs/sources.md with its source."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
# (the golden vectors' name is not flagged: the project carries its own copy, tests/data/firmware-pid-golden.json)
OUTSIDE = re.compile(r"\.\./shared|shared/reference|reference/paper|crazyflie-facts\.md|library-notes\.md")


def _tracked() -> list[Path]:
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    return [ROOT / p for p in out.splitlines() if p and not p.startswith("tests/docs/")]


def test_no_file_points_outside_the_project():
    hits = []
    for p in _tracked():
        try:
            text = p.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue
        hits += [f"{p.relative_to(ROOT)}:{n}" for n, line in enumerate(text.splitlines(), 1) if OUTSIDE.search(line)]
    assert hits == []


def test_every_docs_path_named_in_the_project_exists():
    named = set()
    for p in _tracked():
        if p.suffix in (".py", ".md", ".yaml", ".toml"):
            named |= set(re.findall(r"\bdocs/[\w.-]+\.md\b", p.read_text(encoding="utf-8")))
    assert "docs/sources.md" in named
    assert sorted(d for d in named if not (ROOT / d).exists()) == []


def test_params_taken_from_the_firmware_or_foerster_are_in_sources_md():
    doc = (ROOT / "docs" / "sources.md").read_text(encoding="utf-8")
    assert "International Journal of Control" in doc  # the paper's full reference
    cited = 0
    for line in (ROOT / "firmware_sim" / "params.py").read_text(encoding="utf-8").splitlines():
        m = re.match(r"\s*(?:\w+: \w+ = |[A-Z_]+ = )([-\d.e]+)\s+#.*\((?:FW [\w.]+\.[ch]|FW [A-Z_]+)|"
                     r"\s*\w+: \w+ = ([-\d.e]+)\s+#.*Förster 2015", line)
        if not m:
            continue
        literal = (m.group(1) or m.group(2)).split("e")[0]
        literal = literal[:-2] if literal.endswith(".0") else literal
        cited += 1
        assert re.search(rf"(?<![\d.]){re.escape(literal)}(?!\d)", doc), f"{literal} ({line.strip()})"
    assert cited >= 10
