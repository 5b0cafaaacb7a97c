"""Embedded worker processes, supervised from the service process.

The supervisor thread restarts a worker that died and requeues its job (or
fails it after ``max_attempts``), and kills a worker whose job does not honour
a cancel request within ``cancel_grace_s`` seconds.
"""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..config import Settings
from ..runner import thread_env
from ..store import Lease, Store

REPO_ROOT = Path(__file__).resolve().parents[2]
log = logging.getLogger("service.local")


def worker_environment(threads: int) -> dict[str, str]:
    """Environment of a worker process: this one's, thread limits, the repository on the path."""
    env = dict(os.environ)
    env.update(thread_env(threads))
    path = env.get("PYTHONPATH")
    env["PYTHONPATH"] = (path + os.pathsep if path else "") + str(REPO_ROOT)
    return env


@dataclass
class _Slot:
    index: int
    worker_id: str = ""
    proc: subprocess.Popen | None = None
    started: float = 0.0
    restarts: int = 0


class LocalExecutor:
    """N worker processes (``settings.workers``) claiming jobs from the database."""

    def __init__(self, settings: Settings, store: Store, poll: float = 0.5):
        self.settings = settings
        self.store = store
        self.poll = poll
        self.instance = uuid.uuid4().hex[:8]
        self.slots = [_Slot(i) for i in range(settings.workers)]
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Spawn the workers and the supervisor thread."""
        for slot in self.slots:
            self._spawn(slot)
        self._thread = threading.Thread(target=self._supervise, name="fsi-supervisor",
                                        daemon=True)
        self._thread.start()

    def _spawn(self, slot: _Slot) -> None:
        slot.worker_id = f"local-{self.instance}-{slot.index}-{slot.restarts}"
        data_dir = self.settings.data_dir.resolve()
        cmd = [sys.executable, "-m", "service.worker", "--data-dir", str(data_dir),
               "--worker-id", slot.worker_id,
               "--parent-pid", str(os.getpid()), "--threads", str(self.settings.threads),
               "--checkpoint-every", str(self.settings.checkpoint_every_s)]
        slot.proc = subprocess.Popen(cmd, env=worker_environment(self.settings.threads),
                                     cwd=str(data_dir), stdin=subprocess.DEVNULL)
        slot.started = time.monotonic()

    def _live_ids(self) -> list[str]:
        return [s.worker_id for s in self.slots if s.proc is not None and s.proc.poll() is None]

    def _supervise(self) -> None:
        last_orphan_check = 0.0
        while not self._stop.wait(self.poll):
            with self._lock:
                if self._stop.is_set():
                    return
                try:
                    self._check_workers()
                    if time.monotonic() - last_orphan_check > 5.0:
                        # jobs claimed by no live worker of ours (e.g. by a worker of a killed
                        # service that claimed a job just before it noticed and exited)
                        self.store.requeue(self.settings.max_attempts, "worker lost",
                                           keep=self._live_ids())
                        last_orphan_check = time.monotonic()
                except Exception:  # e.g. the database busy for longer than its timeout
                    log.exception("worker supervisor")

    def _check_workers(self) -> None:
        self._stop_overdue_cancels()
        for slot in self.slots:
            if slot.proc is not None and slot.proc.poll() is not None:
                log.warning("worker %s exited with code %s; restarting it", slot.worker_id,
                            slot.proc.returncode)
                self._replace(slot, f"worker process exited with code {slot.proc.returncode}")

    def _replace(self, slot: _Slot, reason: str) -> None:
        self.store.requeue(self.settings.max_attempts, reason, workers=[slot.worker_id])
        if time.monotonic() - slot.started < 2.0:
            time.sleep(1.0)  # a worker that dies at once: don't spin
        slot.restarts += 1
        self._spawn(slot)

    def _stop_overdue_cancels(self) -> None:
        for job in self.store.overdue_cancels(self.settings.cancel_grace_s):
            for slot in self.slots:
                if slot.worker_id == job["worker"] and slot.proc is not None:
                    log.warning("job %s ignored its cancel request; killing worker %s",
                                job["id"], slot.worker_id)
                    slot.proc.kill()
                    slot.proc.wait()
                    self.store.force_cancelled(Lease(job["id"], job["worker"], job["attempts"]))
                    self._replace(slot, "worker stopped after a cancel request")

    def stop(self) -> None:
        """Stop the supervisor and the workers; their running jobs go back to the queue."""
        self._stop.set()
        with self._lock:
            procs = [s.proc for s in self.slots if s.proc is not None and s.proc.poll() is None]
            for proc in procs:
                proc.send_signal(signal.SIGTERM)
            deadline = time.monotonic() + self.settings.cancel_grace_s
            for proc in procs:
                try:
                    proc.wait(max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
            ids = [s.worker_id for s in self.slots]
            for job in self.store.jobs("running"):
                if job["worker"] in ids:
                    self.store.release(Lease(job["id"], job["worker"], job["attempts"]))
        if self._thread is not None:
            self._thread.join(timeout=5)

    def status(self) -> dict[str, Any]:
        """Executor kind and each worker's id, pid and liveness."""
        return {"executor": "local", "threads_per_worker": self.settings.threads,
                "workers": [{"id": s.worker_id, "pid": s.proc.pid if s.proc else None,
                             "alive": s.proc is not None and s.proc.poll() is None}
                            for s in self.slots]}
