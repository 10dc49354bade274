"""A plugin installed as an outside package would be, for tests that start commands: a site
directory holding the plugin's module and a dist-info with its `trrg_bt` entry point, put
on PYTHONPATH of the command's environment."""

from __future__ import annotations

import os
from pathlib import Path

from trrg_bt.hooks.manager import DISABLE_ENV


def install_plugin(site: Path, name: str, source: str, entry_point: str | None = None) -> Path:
    """`source` as module `trrg_<name>_plugin` of distribution `trrg-<name>` in `site`,
    registered as plugin `entry_point` (default `name`)."""
    dist = site / f"trrg_{name}-0.1.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: trrg-{name}\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        f"[trrg_bt]\n{entry_point or name} = trrg_{name}_plugin\n"
    )
    (site / f"trrg_{name}_plugin.py").write_text(source)
    return site


def environment_with(site: Path, **environ: str) -> dict[str, str]:
    """This process's environment with `site` first on PYTHONPATH and every plugin on."""
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")])
    )
    env.pop(DISABLE_ENV, None)
    env.update(environ)
    return env
