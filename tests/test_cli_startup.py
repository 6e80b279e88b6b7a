"""The `flow` CLI starts fast: commands that do not need torch do not import it."""

from __future__ import annotations

import subprocess
import sys

from tests.conftest import bench_aux


def test_help_and_info_do_not_import_torch():
    aux = bench_aux("iccad04/ibm01/ibm01.aux")
    code = (
        "import sys\n"
        "from flow.cli import cli\n"
        "for args in (['--help'], ['info', sys.argv[1]]):\n"
        "    try:\n"
        "        cli.main(args, standalone_mode=False)\n"
        "    except SystemExit:\n"
        "        pass\n"
        "assert 'torch' not in sys.modules, 'torch was imported'\n"
    )
    res = subprocess.run([sys.executable, "-c", code, str(aux)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "nodes" in res.stdout and "info" in res.stdout
