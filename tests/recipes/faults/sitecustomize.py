"""Faults at a chosen cycle, for the sweep tests: with this folder on ``PYTHONPATH`` and ``DCG_TEST_FAULTS`` set (a
JSON list of ``{"runs": <folder>, "at": <cycle>, "action": "kill" | "pause", "marker": <file>}``), a recipe process
(``recipes/her.py``) whose run folder is ``runs`` or under it, right after writing the metrics row of cycle ``at``,
creates ``marker`` (holding its process id and run folder) and then kills itself (SIGKILL) or sleeps until it is
killed. Each fault happens once: a process that finds its marker made already (a resumed run) goes on. Every other
process, and every process without ``DCG_TEST_FAULTS``, is left alone (but for this folder's processes it stands in
for any other ``sitecustomize`` module: the sweep tests need none).
"""

import json
import os
import signal
import sys
import time

FAULTS = json.loads(os.environ.get("DCG_TEST_FAULTS", "[]"))

if FAULTS and sys.argv and sys.argv[0].endswith("her.py"):
    from dcg.harness.run_folder import RunFolder

    _log = RunFolder.log

    def log(self, row, **kwargs):
        _log(self, row, **kwargs)
        for fault in FAULTS:
            runs, path = str(fault["runs"]), str(self.path)
            if str(row.get(self.step)) != str(fault["at"]) or not (path == runs or path.startswith(runs + "/")):
                continue
            try:
                fd = os.open(fault["marker"], os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                continue
            with os.fdopen(fd, "w") as f:
                json.dump({"pid": os.getpid(), "run": path}, f)
            if fault["action"] == "kill":
                os.kill(os.getpid(), signal.SIGKILL)
            while True:  # "pause": until killed
                time.sleep(60)

    RunFolder.log = log
