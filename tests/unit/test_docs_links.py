"""The docs point at files that exist: every relative Markdown link, every tools/ script and GPU job they name."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", ROOT / "tools" / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
SOURCES = [*sorted((ROOT / "swarm_sim").rglob("*.py")), *sorted((ROOT / "tests").rglob("*.py"))]
SOURCES += [*sorted((ROOT / "tools").rglob("*.py")), *sorted((ROOT / "tools").rglob("*.sh")), ROOT / ".ci" / "run"]
FENCE = re.compile(r"^```.*?^```", re.MULTILINE | re.DOTALL)
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
TOOL = re.compile(r"(?<![\w/.-])tools/[\w/.-]*\w\.(?:py|sh|md)")
GPU_JOB = re.compile(r"(?:bash |`)tools/gpu/run\.sh\s+([a-z][\w-]*)")  # a call: `bash tools/gpu/run.sh JOB` or quoted
NOT_JOBS = {"help"}


def relative_links(page: Path) -> list[str]:
    """Link targets outside fenced code that are paths in this repository (no scheme, not a bare #anchor)."""
    text = FENCE.sub("", page.read_text())
    targets = [m.group(1).split("#", 1)[0] for m in LINK.finditer(text)]
    return [t for t in targets if t and not re.match(r"[a-z][a-z0-9+.-]*:", t)]


def test_relative_links_resolve():
    broken = [
        f"{page.relative_to(ROOT)}: {target}"
        for page in PAGES
        for target in relative_links(page)
        if not (page.parent / target).exists()
    ]
    assert not broken, "links to missing files:\n" + "\n".join(broken)


def test_named_tools_exist():
    """A script moved or retired leaves no page or source naming its old path (recorded data files may)."""
    named = {(path.relative_to(ROOT), tool) for path in PAGES + SOURCES for tool in TOOL.findall(path.read_text())}
    missing = sorted(f"{path}: {tool}" for path, tool in named if not (ROOT / tool).exists())
    assert not missing, "names of scripts that do not exist:\n" + "\n".join(missing)


def test_named_gpu_jobs_exist():
    jobs = ROOT / "tools" / "gpu" / "jobs"
    named = {(path.relative_to(ROOT), job) for path in PAGES + SOURCES for job in GPU_JOB.findall(path.read_text())}
    missing = sorted(f"{path}: {job}" for path, job in named if job not in NOT_JOBS and not (jobs / f"{job}.sh").exists())
    assert not missing, "GPU jobs that tools/gpu/jobs/ lacks:\n" + "\n".join(missing)


def test_every_gpu_job_is_documented():
    readme = (ROOT / "tools" / "README.md").read_text()
    jobs = sorted(path.stem for path in (ROOT / "tools" / "gpu" / "jobs").glob("*.sh"))
    undocumented = [job for job in jobs if f"| `{job}` |" not in readme]
    assert not undocumented, f"jobs without a row in tools/README.md: {undocumented}"
