"""`python -m crashmc`: the README's main job on the embedded example."""

import subprocess
import sys


def test_main_job_solves_the_published_case_both_ways():
    out = subprocess.run([sys.executable, "-m", "crashmc"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "delta-V, vehicle 1" in out.stdout and "22.860" in out.stdout
    assert "status: momentum OK, energy OK" in out.stdout
    assert "ILLUSTRATIVE crash3 study" in out.stdout and "1,000,000 samples" in out.stdout
    assert "BES, vehicle 2" in out.stdout
