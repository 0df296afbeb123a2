"""A non-editable install (`pip install .`, as a wheel would be) carries its data files:
the thesis's measured forces, the thesis numbers of the reproduction table, the SLURM
template."""
from __future__ import annotations

import site
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHECK = r"""
import sys, silcsim
from pathlib import Path
assert silcsim.__file__.startswith(sys.prefix), silcsim.__file__   # the venv's copy
from silcsim.report.figures import read_experiments
from silcsim.report.reproduction import thesis_numbers
from silcsim.campaign.slurm import template_text
exp = read_experiments()
assert len(exp) >= 1 and 0.519 in list(exp["fracture_force_kN"]), exp
assert thesis_numbers()["resolution_study"]["rows"][0][2] == 5.15
assert "run-job" in template_text()
print("OK", silcsim.__file__)
"""


def _venv_seeing_this_environment(venv: Path) -> Path:
    """A fresh venv whose own site-packages come first, then this interpreter's (a venv
    or the base install alike: --system-site-packages would see only the base
    interpreter's, not an outer venv's). Plain path entries, so the outer environment's
    .pth hooks (an editable silcsim) do not run in it."""
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = venv / "bin" / "python"
    inner = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()"
                            "['purelib'])"], capture_output=True, text=True, check=True)
    outer = [p for p in site.getsitepackages() + [site.getusersitepackages()]
             if Path(p).is_dir()]
    (Path(inner.stdout.strip()) / "_outer_environment.pth").write_text("\n".join(outer) + "\n")
    return py


def test_non_editable_install_has_its_data_files(tmp_path):
    py = _venv_seeing_this_environment(tmp_path / "venv")
    res = subprocess.run([str(py), "-m", "pip", "install", "--no-deps",
                          "--quiet", str(ROOT)], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    out = subprocess.run([str(py), "-c", CHECK], capture_output=True, text=True,
                         cwd=tmp_path, timeout=300)
    assert out.returncode == 0 and out.stdout.startswith("OK"), out.stdout + out.stderr
