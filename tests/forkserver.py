"""A fork server for tests that run many ``python -m mammrl.X`` commands.

Each command still runs in its own process (a fresh ``fork`` of this one, so no state leaks
from one command into the next), but torch, torchrl and mammrl are imported once here instead
of once per command: on a 2-core machine the imports cost about 10 s a command.

Protocol: one JSON object a line on stdin, ``{"argv": [...], "cwd": ..., "out": ..., "err":
..., "timeout": ...}`` with ``argv`` as after ``python`` (``["-m", module, *args]`` or
``["-c", code]``); the reply is the command's exit status, one line on stdout. Tests use it
through ``ForkServer``.
"""

import json
import os
import runpy
import signal
import subprocess
import sys
import time
import traceback
from pathlib import Path

PRELOAD = ("torch", "torchrl", "hydra", "mammrl.training.loop", "mammrl.evaluation", "matplotlib")


class ForkServer:
    """Runs ``python *argv`` commands as forks of one process started with ``env``."""

    def __init__(self, env: dict[str, str], logs: Path):
        self.logs = logs
        self.logs.mkdir(parents=True, exist_ok=True)
        self.count = 0
        self.proc = subprocess.Popen(
            [sys.executable, __file__],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )
        assert self.proc.stdout.readline() == "ready\n", "the fork server did not start"

    def run(self, argv: list[str], cwd: Path, timeout: int = 600) -> subprocess.CompletedProcess:
        """As ``subprocess.run([sys.executable, *argv], cwd=cwd, capture_output=True)``."""
        self.count += 1
        out, err = self.logs / f"{self.count}.out", self.logs / f"{self.count}.err"
        job = {"argv": argv, "cwd": str(cwd), "out": str(out), "err": str(err), "timeout": timeout}
        self.proc.stdin.write(json.dumps(job) + "\n")
        self.proc.stdin.flush()
        rc = int(self.proc.stdout.readline())
        return subprocess.CompletedProcess(argv, rc, out.read_text(), err.read_text())

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=60)


def _exit_status(exc: SystemExit) -> int:
    """The status ``python`` gives for this SystemExit (None 0, an int itself, else 1)."""
    if exc.code is None:
        return 0
    if isinstance(exc.code, int):
        return exc.code
    print(exc.code, file=sys.stderr)
    return 1


def _child(argv: list[str], cwd: str, out: str, err: str) -> None:
    """Run one command as ``python *argv`` would, then exit the forked process normally."""
    os.chdir(cwd)
    sys.path[0] = cwd  # python -m / -c put the working directory first
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    os.dup2(os.open(out, os.O_WRONLY | os.O_CREAT | os.O_TRUNC), 1)
    os.dup2(os.open(err, os.O_WRONLY | os.O_CREAT | os.O_TRUNC), 2)
    try:
        if argv[0] == "-m":
            sys.argv = [argv[1], *argv[2:]]
            runpy.run_module(argv[1], run_name="__main__", alter_sys=True)
        else:
            sys.argv = ["-c", *argv[2:]]
            exec(compile(argv[1], "<string>", "exec"), {"__name__": "__main__"})
        status = 0
    except SystemExit as exc:
        status = _exit_status(exc)
    except BaseException:
        traceback.print_exc()
        status = 1
    sys.exit(status)  # a normal interpreter exit: atexit handlers run, buffers are flushed


def main() -> None:
    for name in PRELOAD:
        __import__(name)
    sys.stdout.write("ready\n")
    sys.stdout.flush()
    for line in sys.stdin:
        job = json.loads(line)
        sys.stdout.flush()
        pid = os.fork()
        if pid == 0:
            _child(job["argv"], job["cwd"], job["out"], job["err"])
        deadline = time.monotonic() + job.get("timeout", 600)
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                break
            if time.monotonic() > deadline:
                os.kill(pid, signal.SIGKILL)
                _, status = os.waitpid(pid, 0)
                break
            time.sleep(0.02)
        sys.stdout.write(f"{os.waitstatus_to_exitcode(status)}\n")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
