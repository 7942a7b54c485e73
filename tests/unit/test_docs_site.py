"""The docs site builds with warnings as errors (mkdocs.yml: strict), its configuration
reference generated from the models, and no page speaks of how the product came to be."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_the_docs_site_builds_strictly_with_the_generated_config_reference(tmp_path):
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1", "DISABLE_MKDOCS_2_WARNING": "true"}
    p = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path / "site")],
                       cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    config = (tmp_path / "site" / "reference" / "config" / "index.html").read_text()
    # every field of a model is on the page, with its own description
    from fleet.config import Law

    for name, field in Law.model_fields.items():
        assert f"<code>{name}</code>" in config, name
    assert "the pursuit gain" not in config and "module:callable" in config
    api = (tmp_path / "site" / "reference" / "api" / "index.html").read_text()
    assert "Measurements" in api and "fleet_sim" in api


def test_no_page_speaks_of_waves_sessions_or_issue_numbers():
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    code = [*sorted((ROOT / "fleet").rglob("*.py")), *sorted((ROOT / "agents").rglob("*.py")),
            *sorted((ROOT / "tracker_sim").rglob("*.py"))]
    bad = []
    history = re.compile(r"\bwaves?\b|\bsession's|this session|\bissue [0-9]+", re.I)
    for path in pages + code:
        for k, line in enumerate(path.read_text().splitlines(), 1):
            if history.search(line) and not re.search(r"zenoh session|session's (whole|link)", line, re.I):
                bad.append(f"{path.relative_to(ROOT)}:{k}: {line.strip()[:100]}")
    assert bad == [], "\n".join(bad[:40])
