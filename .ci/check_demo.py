"""Check a finished ``pathfollow paper`` folder: files, links and the Checks table.

Usage: ``python .ci/check_demo.py results/paper``. Exits 1 and lists the problems when
report.md, a figure or report.html is missing, a link of report.md does not resolve, or
report.md's Checks table is not the one the saved results give or has a check not met.
"""

from __future__ import annotations

import sys
from pathlib import Path

from pathfollow.studies.paper_checks import parse_checks, verify_report


def main(folder: str) -> int:
    out = Path(folder)
    problems = verify_report(out)
    if problems:
        print(f"{out}: {len(problems)} problem(s)", file=sys.stderr)
        for p in problems:
            print(f"  - {p}", file=sys.stderr)
        return 1
    checks = parse_checks((out / "report.md").read_text(encoding="utf-8"))
    for c in checks:
        print(f"  {c.name}: {c.value} ({c.bound})")
    print(f"{out}: {len(checks)} of {len(checks)} checks met; files and links present")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "results/paper"))
