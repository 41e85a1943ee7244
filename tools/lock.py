"""Write the lock file (``constraints.txt``) from the environment a Python interpreter runs in.

Run by ``make lock`` with the interpreter of an environment that has just installed the newest releases and
passed the whole suite; not part of the package. It lists, as ``name==version``, every distribution pip
installed there (``pip inspect``), the project itself (an editable install) left out, and pip, setuptools
and wheel kept, so that the Makefile's environment is made with the same installer and build backend.
Distributions pip did not install (the ``.egg-info`` metadata some ROS 2 wheels carry inside them) are not
on the index and are left out too.
"""

from __future__ import annotations

import json
import platform
import subprocess
import sys

HEADER = """\
# The environment `make demo`, `make test` and CI install: every distribution at an exact version.
# Written by `make lock` (tools/lock.py) after the whole suite passed against the newest releases,
# on CPython {python}, {system} {machine}. Do not edit by hand: run `make lock`.
# pyproject.toml keeps the compatible ranges, for installing the library into your own environment."""


def editable(item: dict[str, object]) -> bool:
    """Whether ``pip inspect``'s ``item`` is an editable install (the project itself)."""
    url = item.get("direct_url")
    return isinstance(url, dict) and bool(url.get("dir_info", {}).get("editable"))


def main() -> None:
    report = json.loads(subprocess.run([sys.executable, "-m", "pip", "inspect"], check=True,
                                       capture_output=True, text=True).stdout)
    pins = sorted(((item["metadata"]["name"], item["metadata"]["version"]) for item in report["installed"]
                   if item.get("installer") == "pip" and not editable(item)),
                  key=lambda pin: pin[0].lower())
    print(HEADER.format(python=platform.python_version(), system=platform.system(),
                        machine=platform.machine()))
    for name, version in pins:
        print(f"{name}=={version}")


if __name__ == "__main__":
    main()
