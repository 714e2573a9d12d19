"""A process built by run_process prints every thread's stack on SIGUSR1 and keeps running."""
from __future__ import annotations

import signal

from helpers import Proc

APP = """
import sys
from common.cli.process import run_process
from common.config import load_config

class App:
    def __init__(self, cfg, stop, stack):
        self.stop = stop

    def run(self):
        self.stop.wait()

sys.exit(run_process("dumptest", load_config(environ={}), App))
"""


def test_sigusr1_prints_every_threads_stack_and_the_process_runs_on():
    proc = Proc("dumptest", ["-c", APP])
    try:
        proc.wait_line("hubot-dumptest: up")
        proc.proc.send_signal(signal.SIGUSR1)
        proc.wait_line("most recent call first", timeout_s=10.0)
        assert any("in run" in line for line in proc.lines), proc.output  # the main thread, waiting in App.run
        assert proc.proc.poll() is None
        assert proc.interrupt() == 0
    finally:
        proc.ensure_dead()
