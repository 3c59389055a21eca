"""``python -m orchestrate.check.worker CHECK UNZIP_DIR RESULT_FILE``: one behaviour check in
a process of its own (see ``isolation.run_in_subprocess``)."""

import os
import sys

from .isolation import worker

worker(*sys.argv[1:4])
sys.stdout.flush()
# skip interpreter teardown: some FMUs (pythonfmu's) do not survive it gracefully
os._exit(0)
