"""Name every dependency with a release newer than pyproject.toml allows.

CI's two runs of the suite test the lowest and the newest versions the bounds allow; users
never get a version beyond them. This says when a release beyond the bounds has come out
(MuJoCo 4.2, say), so that the bound is raised after the suite has passed with it, before
users ask for it. It only reports: it exits 0 whatever it finds, or when PyPI cannot be asked.
"""

import subprocess
import sys
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.version import InvalidVersion, Version


def newest_release(name: str) -> Version | None:
    """The newest final release of `name` on the package index, or None if it can't be asked."""
    try:
        answer = subprocess.run([sys.executable, "-m", "pip", "index", "versions", name],
                                capture_output=True, text=True, timeout=20)
    except subprocess.TimeoutExpired:
        return None
    for line in answer.stdout.splitlines():
        if line.startswith("Available versions:"):
            versions = []
            for text in line.split(":", 1)[1].split(","):
                try:
                    versions.append(Version(text.strip()))
                except InvalidVersion:
                    continue
            final = [v for v in versions if not v.is_prerelease]
            return max(final, default=None)
    return None


def main() -> None:
    project = tomllib.loads(Path("pyproject.toml").read_text())["project"]
    beyond = []
    for line in project["dependencies"]:
        requirement = Requirement(line)
        newest = newest_release(requirement.name)
        if newest is not None and not requirement.specifier.contains(newest):
            beyond.append(f"{requirement.name} {newest} (bounds {requirement.specifier})")
    if beyond:
        print("newer releases than pyproject.toml allows, untested: " + "; ".join(beyond))
    else:
        print("newer releases: none beyond pyproject.toml's bounds")


if __name__ == "__main__":
    main()
