"""``python -m orchestrate.check.worker CHECK UNZIP_DIR RESULT_FILE ISOLATION``: one check in a
process of its own (see ``isolation.run_in_subprocess``; ISOLATION: JSON, null or the settings
of ``proxied.how_checked``); ``python -m orchestrate.check.worker
--serve``: the warm worker that forks one child per check (``isolation.serve``)."""

import json
import os
import sys

from .isolation import serve, worker

if sys.argv[1:] == ["--serve"]:
    serve()
else:
    worker(*sys.argv[1:4], isolation=json.loads(sys.argv[4]))
sys.stdout.flush()
# skip interpreter teardown: some FMUs (pythonfmu's) do not survive it gracefully
os._exit(0)
