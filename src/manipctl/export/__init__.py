"""Export a design's control laws for the drives: one C99 pair per joint (and the coordinator).

``manipctl export RUN_DIR|design.json --target c --out DIR`` (docs/export.md). The pieces:

* :mod:`manipctl.export.laws`: the design's laws on a control grid, as plain data per joint;
* :mod:`manipctl.export.c_source`: their C text (the simulator's arithmetic, operation for operation);
* :mod:`manipctl.export.writer`: the files (sources, README for the integrator, Makefile) and the folder;
* :mod:`manipctl.export.source`: what a saved run folder or design file says about the grid;
* :mod:`manipctl.export.build`: compiling with the system C compiler and loading through cffi.
"""

from manipctl.export.laws import ExportedLaws, exported_laws
from manipctl.export.writer import STRICT_FLAGS, export_files, write_export

__all__ = ["ExportedLaws", "exported_laws", "export_files", "write_export", "STRICT_FLAGS"]
