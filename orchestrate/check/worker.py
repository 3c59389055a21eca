"""``python -m orchestrate.check.worker CHECK UNZIP_DIR RESULT_FILE``: one check in a process
of its own (see ``isolation.run_in_subprocess``); ``python -m orchestrate.check.worker
--serve``: the warm worker that forks one child per check (``isolation.serve``)."""

import os
import sys

from .isolation import serve, worker

if sys.argv[1:] == ["--serve"]:
    serve()
else:
    worker(*sys.argv[1:4])
sys.stdout.flush()
# skip interpreter teardown: some FMUs (pythonfmu's) do not survive it gracefully
os._exit(0)
