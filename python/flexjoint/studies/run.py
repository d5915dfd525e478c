"""The study driver: resume from the results file, run the missing tasks on Dask (a
``LocalCluster`` of worker processes, or a scheduler's address) or in-process (``"sync"``),
append each finished row, summarize.

Resilience comes from two facts: every task is seeded and idempotent (so the scheduler may run
a task again on another worker when its worker dies, and a rerun of the study skips every task
whose row is already in the file), and only the driver writes the file, one complete fsynced
line per row (:mod:`.store`), holding the results file's lock for the whole run (a second run on
the same output is refused, :class:`.store.Lock`)."""

from __future__ import annotations

import os
import sys
import time

from .._files import refuse_overwrite
from ..errors import MissingDependencyError, StudyError
from . import store
from .spec import FORMAT, Spec, fingerprint_sha256, load_spec
from .summary import summarize
from .tasks import run_task

_INSTALL = 'pip install "flexjoint[dask]" (or pip install "dask[distributed]")'


def study(spec, *, scheduler: str | None = None, workers: int | None = None, progress=None,
          base: str | None = None, chunk: int | None = None) -> dict:
    """Run the study ``spec`` (a SPEC.toml path or a parsed mapping; docs/studies.md; ``base``:
    the directory its relative paths start from, by default the file's own or the current one).

    ``scheduler``: None or ``"local"`` starts a Dask ``LocalCluster`` of ``workers`` processes
    (default: one per core) with one thread each; ``"tcp://host:8786"`` uses that cluster's
    scheduler (its workers need flexjoint installed, and for a diagnosis study the cases
    directory at the same path); ``"sync"`` runs every task in this process, in task order,
    without Dask. The rows are the same whichever is used. ``chunk``: study tasks per Dask task
    (default: up to 32, so that each worker gets at least 4 chunks; a chunk is the work a killed
    worker loses, the row stays the unit of resume).

    Rows already in the results file (the spec's ``output``) are kept and their tasks skipped;
    a file written for another spec is refused. ``progress``: a callable given each new row.
    Returns ``output``, ``tasks``, ``skipped`` (rows found), ``computed`` (keys run now, in
    finishing order), ``rows`` (every row, in task order), ``summary``, ``notes``,
    ``scheduler`` and ``seconds``."""
    t0 = time.perf_counter()
    s = spec if isinstance(spec, Spec) else load_spec(spec, base=base)
    if scheduler not in (None, "local", "sync") and not str(scheduler).startswith(("tcp://", "tls://", "inproc://")):
        raise StudyError(f"scheduler = {scheduler!r}: expected 'local', 'sync' or a scheduler address "
                         "(tcp://host:8786)", where="scheduler")
    if progress is not None and not callable(progress):
        raise StudyError(f"progress = {progress!r}: expected a callable (given each new row) or None",
                         where="progress")
    for name, v in (("workers", workers), ("chunk", chunk)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
            raise StudyError(f"{name} = {v!r}: expected a positive integer", where=name)
    if scheduler != "sync":
        _import_dask()
    refuse_overwrite({"output": s.output}, s.inputs)
    header = {"flexjoint_study": FORMAT, "kind": s.kind, "spec": s.path, "tasks": len(s.tasks),
              "fingerprint_sha256": fingerprint_sha256(s.fingerprint), "fingerprint": s.fingerprint}
    with store.Lock(s.output):  # one writer: a second run on this output is refused
        return _study(s, header, scheduler, workers, chunk, progress, t0)


def _study(s: Spec, header: dict, scheduler, workers, chunk, progress, t0) -> dict:
    done, notes, end = _resume(s, header)
    todo = [(k, t) for k, t in zip(s.keys, s.tasks) if k not in done]
    computed = []
    out = store.Appender(s.output, header, end)
    try:
        def accept(key: str, task: dict, reply: dict) -> None:
            if "spec_error" in reply:
                raise StudyError(f"{s.where}: the task {key} was refused for its settings: {reply['spec_error']} "
                                 f"(the {len(done)} rows already written are kept)", where=key)
            if key in done:  # the same task finished twice (a retried task): the first row stands
                return
            row = {"key": key, "task": task, "result": reply["result"]}
            out.add(row)
            done[key] = row
            computed.append(key)
            if progress is not None:
                progress(row)

        used = _run(s, todo, accept, scheduler, workers, chunk)
    finally:
        out.close()
    rows = [done[k] for k in s.keys]
    return {"output": s.output, "tasks": len(s.tasks), "skipped": len(s.tasks) - len(todo), "computed": computed,
            "rows": rows, "summary": summarize(s, rows), "notes": notes, "scheduler": used,
            "seconds": time.perf_counter() - t0}


def _import_dask():
    try:
        import distributed
    except ImportError:
        raise MissingDependencyError("a study on Dask needs dask.distributed, which is not installed: "
                                     f"{_INSTALL}; or run it in-process with scheduler='sync' (--scheduler sync)"
                                     ) from None
    return distributed


def _resume(s: Spec, header: dict) -> tuple[dict, list[str], int | None]:
    """The rows already in the results file by key (none when it does not exist), the notes, and
    where to append. A file of another spec, or a row of a task the spec does not have, is refused."""
    if not os.path.exists(s.output):
        return {}, [], None
    old, rows, notes, end = store.read(s.output)
    if not rows and old.get("fingerprint_sha256") != header["fingerprint_sha256"]:
        # a header without rows (left by a failed run of an earlier version): no results to keep
        notes.append(f"{s.output} held a header and no rows (of another spec): replaced")
        return {}, notes, None
    if old.get("fingerprint_sha256") != header["fingerprint_sha256"]:
        fp = old.get("fingerprint") or {}
        diff = sorted(k for k in {*fp, *s.fingerprint} if fp.get(k) != s.fingerprint.get(k))
        raise StudyError(f"{s.where}: the results file '{s.output}' was written for another study (differs in: "
                         f"{', '.join(diff) or 'its header'}); choose another output or remove the file to start "
                         "over", where="output")
    keys, done = set(s.keys), {}
    for row in rows:
        if row["key"] not in keys:
            raise StudyError(f"'{s.output}': row {row['key']} is not a task of {s.where}", where="output")
        done.setdefault(row["key"], row)
    if done:
        notes.append(f"resumed: {len(done)} of {len(s.tasks)} rows already in {s.output}")
    return done, notes, end


def _run(s: Spec, todo, accept, scheduler, workers, chunk) -> str:
    if scheduler == "sync":
        for key, task in todo:
            accept(key, task, run_task(s.context, task))
        return "sync"
    if not todo:  # every row resumed: nothing to run, so no cluster is started or connected to
        return "none (every task's row was already in the output)"
    distributed = _import_dask()
    from distributed.scheduler import KilledWorker

    cluster = None
    if scheduler in (None, "local"):
        n = workers or os.cpu_count() or 1
        # One thread per worker process; the core's own rayon pool too (the diagnosis' parallel
        # refits), so that n workers use n cores. Results do not depend on the thread count.
        env = {"RAYON_NUM_THREADS": "1", "FLEXJOINT_THREADS": "1"}
        cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                                           env=env)
        address, used = cluster, f"LocalCluster({n} workers)"
    else:
        address, used = scheduler, str(scheduler)
    try:
        try:
            client = distributed.Client(address)
        except OSError as e:  # unreachable or refused (after Dask's connect timeout, 30 s by default)
            raise StudyError(f"scheduler = {used!r}: cannot connect to the Dask scheduler: {e} (is it running? "
                             "--scheduler local or sync run without one)", where="scheduler") from None
        with client:
            if not todo:
                return used
            # The shared context (the model's text) as a task of its own, not scattered data: a
            # worker that dies holding it is recomputed from the graph like any other task.
            ctx = client.submit(_context, s.context, key=f"flexjoint-study-{_task_id(s, 'context')}", pure=False)
            n = chunk or max(1, min(32, len(todo) // (4 * _n_workers(client))))
            chunks = [todo[i:i + n] for i in range(0, len(todo), n)]
            futures = {client.submit(run_chunk, ctx, [t for _, t in c], key=f"flexjoint-study-{_task_id(s, c[0][0])}",
                                     pure=False): c for c in chunks}
            try:
                for fut in distributed.as_completed(futures):
                    c = futures[fut]
                    try:
                        replies = fut.result()
                    except KilledWorker as e:
                        raise StudyError(f"{s.where}: the chunk of tasks from {c[0][0]} killed its worker repeatedly "
                                         f"({e}); the rows written so far are kept and a rerun resumes",
                                         where=c[0][0]) from None
                    for (key, task), reply in zip(c, replies):
                        accept(key, task, reply)
            finally:
                client.cancel(list(futures))
    finally:
        if cluster is not None:
            cluster.close()
    return used


def run_chunk(context: dict, tasks: list[dict]) -> list[dict]:
    """Several study tasks in one Dask task (in order): fewer round trips for short tasks."""
    return [run_task(context, t) for t in tasks]


def _n_workers(client) -> int:
    return max(1, len(client.scheduler_info().get("workers", {})))


def _context(context: dict) -> dict:
    return context


def _task_id(s: Spec, key: str) -> str:
    from .._files import sha256_bytes

    return sha256_bytes(f"{fingerprint_sha256(s.fingerprint)}:{key}".encode())[:24]


def main_progress(total: int):
    """A progress callable for the command line: a line on stderr every 5% of the tasks."""
    state = {"n": 0, "next": 0.0}

    def show(row: dict) -> None:
        state["n"] += 1
        if state["n"] / total >= state["next"]:
            print(f"study: {state['n']} new rows (of {total} tasks)", file=sys.stderr)
            state["next"] = state["n"] / total + 0.05

    return show
