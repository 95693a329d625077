"""Write requirements.txt from a `pip install --dry-run --report` of requirements.in.

Why not `pip freeze`: the ROS 2 wheels on PyPI are published as `ros-<pkg>`
(e.g. `ros-action-msgs`) but their metadata names the distribution `action_msgs`,
so `pip freeze` writes names that PyPI does not serve and a fresh machine cannot
install the lock. The dry-run report keeps the index's project name.

    python tools/lock_requirements.py report.json > requirements.txt
"""
import json
import re
import sys


def project_name(url: str) -> str:
    """The index project of a wheel or sdist, from its file name (PEP 427/625)."""
    filename = url.rsplit("/", 1)[-1]
    stem = re.sub(r"(\.tar\.gz|\.zip|\.whl)$", "", filename)
    return re.split(r"-\d", stem, maxsplit=1)[0].replace("_", "-").lower()


def main(report_path: str) -> None:
    with open(report_path) as f:
        report = json.load(f)
    pins = sorted(
        (project_name(item["download_info"]["url"]), item["metadata"]["version"])
        for item in report["install"]
    )
    print("# Pinned by `make lock` (tools/lock_requirements.py) from requirements.in.")
    for name, version in pins:
        print(f"{name}=={version}")


if __name__ == "__main__":
    main(sys.argv[1])
