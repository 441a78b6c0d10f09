"""A worker that runs ``paradapt`` commands in forked children, for the hostile-input tests.

Started by the tests as a subprocess whose ``preexec_fn`` sets ``RLIMIT_AS`` (the limit
every child inherits). It imports the CLI and every command once, then reads one JSON
request per line on stdin — ``{"argv": [...], "cwd": "..."}`` — and for each forks a
child that changes to ``cwd``, arms a ``SIGALRM`` after ``timeout_s`` and runs
``paradapt.cli.main(argv)`` in-process with stdout and stderr sent to files. It answers
one JSON line: the exit status (or the signal that ended the child: SIGALRM is the
timeout), stdout and stderr. A fork costs milliseconds where a fresh interpreter costs a
second of imports, so the whole matrix of commands × hostile inputs stays cheap while
each command still runs in its own bounded process.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import tempfile


def _child(argv: list[str], cwd: str, out: str, err: str, timeout_s: int) -> None:
    fo = os.open(out, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    fe = os.open(err, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    os.dup2(fo, 1)
    os.dup2(fe, 2)
    os.chdir(cwd)
    signal.alarm(timeout_s)
    code = 1
    try:
        from paradapt.cli import main

        code = int(main(argv))
    except SystemExit as exc:  # argparse's refusals
        code = exc.code if isinstance(exc.code, int) else 2
    except BaseException:  # noqa: BLE001 - reported as a traceback on stderr
        import traceback

        traceback.print_exc()
        code = 1
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)


def serve() -> None:
    os.environ.setdefault("MPLBACKEND", "Agg")
    import matplotlib

    matplotlib.use("Agg")
    import paradapt.caspr  # noqa: F401
    import paradapt.experiment  # noqa: F401
    import paradapt.plots  # noqa: F401
    import paradapt.sweep  # noqa: F401
    import paradapt.tune  # noqa: F401
    from paradapt.cli import build_parser

    build_parser()  # every command module
    timeout_s = int(sys.argv[1]) if len(sys.argv) > 1 else 60
    tmp = tempfile.mkdtemp(prefix="paradapt-worker-")
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        req = json.loads(line)
        out, err = os.path.join(tmp, "out"), os.path.join(tmp, "err")
        pid = os.fork()
        if pid == 0:
            _child(req["argv"], req["cwd"], out, err, timeout_s)
        _, status = os.waitpid(pid, 0)
        rep = {"rc": os.waitstatus_to_exitcode(status)}
        for key, path in (("out", out), ("err", err)):
            with open(path, encoding="utf-8", errors="replace") as fh:
                rep[key] = fh.read(20_000)
        print(json.dumps(rep), flush=True)


if __name__ == "__main__":
    serve()
