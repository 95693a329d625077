"""Which packages a set of modules pulls in, read in a fresh interpreter: the check the
packages' tests make that their cores (and the shared pure modules) import no ROS."""
from __future__ import annotations

import json
import subprocess
import sys


def loaded_packages(modules, packages) -> list:
    """The top-level names among `packages` that importing `modules` (in a new Python
    process, so nothing loaded by the caller counts) brings into sys.modules, sorted."""
    code = ('import json, sys\n' + ''.join(f'import {m}\n' for m in modules)
            + "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules} & "
            + f"{set(packages)!r})))\n")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])
