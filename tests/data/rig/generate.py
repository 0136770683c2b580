#!/usr/bin/env python3
"""Write every rig-format fixture in tests/data/rig (run from the repository root).

Each format has its own writer script, generate_<format>.py, which uses the format's own
third-party writer (nptdms, asammdf, pyuff, scipy.io.savemat, h5py) and puts its files
in tests/data/rig/<format>/, with SOURCE.txt naming the writer and its version.
"""
import pathlib
import runpy

here = pathlib.Path(__file__).parent
for script in sorted(here.glob("generate_*.py")):
    print("running", script.name)
    runpy.run_path(str(script), run_name="__main__")
