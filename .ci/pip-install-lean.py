"""Install Python requirements with the least disk space at any moment.

torch on PyPI comes only with its CUDA libraries (no CPU-only build is there): about 3 GB of
wheels that unpack to about 5.4 GB. A plain `pip install` downloads every wheel first, keeps a
second copy in its cache and only then unpacks, which needs about twice the installed size and
ran a CI machine out of disk. Here the requirements are resolved first (`--dry-run --report`,
which reads metadata only), then the compiled wheels are installed one at a time and the
pure-Python ones together, without pip's cache, so the disk holds the installed set plus one
wheel. A last ordinary install adds the project itself (and checks that everything resolves).

Usage: python .ci/pip-install-lean.py -e 'training[dev,train]'
"""

import json
import os
import subprocess
import sys
import tempfile

PIP = [sys.executable, "-m", "pip", "--no-cache-dir"]


def pip(*args: str) -> None:
    subprocess.run([*PIP, *args], check=True)


def main(requirements: list[str]) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        report = os.path.join(tmp, "report.json")
        pip("install", "-q", "--dry-run", "--report", report, *requirements)
        with open(report, encoding="utf-8") as f:
            resolved = json.load(f)["install"]
    compiled, pure = [], []
    for item in resolved:
        info = item["download_info"]
        if not info["url"].endswith(".whl"):
            continue  # the local project (editable) or an sdist: the final install builds it
        spec = f'{item["metadata"]["name"]}=={item["metadata"]["version"]}'
        (pure if info["url"].endswith("-any.whl") else compiled).append(spec)
    for spec in compiled:
        pip("install", "-q", "--no-deps", spec)
    if pure:
        pip("install", "-q", "--no-deps", *pure)
    pip("install", "-q", *requirements)


if __name__ == "__main__":
    main(sys.argv[1:])
