"""flow.stages.steps and flow.stages.runner do not import each other (the shared types live in context)."""

from __future__ import annotations

import subprocess
import sys


def test_steps_does_not_import_runner():
    code = ("import sys, flow.stages.context, flow.stages.steps\n"
            "steps = sys.modules['flow.stages.steps']\n"
            "assert 'flow.stages.runner' not in sys.modules, 'steps pulled in the runner'\n"
            "steps.default_stages()\n"
            "assert 'flow.stages.runner' not in sys.modules, 'default_stages pulled in the runner'\n")
    # flow.stages/__init__ imports the runner: load the two modules without the package's __init__
    loader = ("import sys, types, pathlib, flow\n"
              "pkg = types.ModuleType('flow.stages')\n"
              "pkg.__path__ = [str(pathlib.Path(flow.__file__).parent / 'stages')]\n"
              "sys.modules['flow.stages'] = pkg\n")
    res = subprocess.run([sys.executable, "-c", loader + code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_runner_reexports_the_shared_types():
    from flow.stages import context, runner

    for name in ("RunConfig", "SeedContext", "SeedOutcome", "Stage"):
        assert getattr(runner, name) is getattr(context, name)
