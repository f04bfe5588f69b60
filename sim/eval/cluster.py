"""An evaluation spread over a Ray cluster (issue 13 §4): ``python -m sim.evaluate ... --ray [ADDRESS]``.

``cluster_rows`` is the one entry ``sim.eval.runner.backend_rows`` calls: it submits one Ray task
per episode (``--backend loop``) or per batch of ``--batch-size`` episodes (``--backend batch``,
``sim.eval.batch``), each asking for one CPU, and yields each task's rows as it finishes. The runner
writes them to the same resumable CSV as the local backends (same rows, same identity checks;
``sim.report`` reads it unchanged), so a killed or failed cluster run resumes where it stopped, on a
cluster or locally.

Pointing it at a cluster:

- on the head node ``ray start --head`` (it prints the address; ``ray start --address HEAD:6379`` on
  every other node), then on the head ``python -m sim.evaluate ... --ray auto``;
- from another machine through Ray Client: ``--ray ray://HEAD:10001`` (the head's client port);
- ``--ray`` without a value: Ray's own discovery (``RAY_ADDRESS``, else a cluster started on this
  machine, else a new local one); ``--ray local``: a new local instance with ``--jobs`` CPUs.

Every node needs this repository installed in the same Python environment as the driver
(``pip install -e '.[cluster]'``), the shipped weights, and the data a world needs (``SCAN_DATA_DIR``
for scans); each node builds its scenes into its own ``SCENE_CACHE_DIR``. Tasks run the same code
as the local workers (``runner._worker``, ``batch.batch_worker``), so the rows do not depend on
where an episode ran, apart from the timing columns.
"""

from __future__ import annotations

import os
from collections.abc import Iterator

from sim.config import RunConfig
from sim.configtree import ConfigError


def run_chunk(backend: str, jobs: list[tuple[RunConfig, int]], rays: str = "cpu",
              device: str = "cpu", rmp: str = "numpy") -> list[dict]:
    """The rows of ``jobs`` ((cfg, episode index)) by ``backend`` (``rays``/``device``/``rmp``: the
    batch loop's backends): what one Ray task runs."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if backend == "batch":
        from sim.eval.batch import batch_worker

        return batch_worker(jobs, rays, device, rmp)
    from sim.eval.runner import _worker

    return [_worker(job) for job in jobs]


def _ray():
    try:
        import ray
    except ImportError as e:
        raise ConfigError("--ray needs Ray: pip install -e '.[cluster]' (ray>=2.9)") from e
    return ray


def connect(address: str, cpus: int) -> bool:
    """Join the cluster at ``address`` (``""``: Ray's discovery, ``"local"``: a new local instance of
    ``cpus`` CPUs); True when this call started Ray here (and so shuts it down after), False when
    this process was already connected."""
    ray = _ray()
    if ray.is_initialized():
        return False
    try:
        if address == "local":
            ray.init(address="local", num_cpus=max(int(cpus), 1), include_dashboard=False)
        else:
            ray.init(address=address or None)
    except (ConnectionError, RuntimeError, ValueError) as e:  # no cluster there: one line, no traceback
        raise ConfigError(f"--ray {address or '(discovery)'}: {str(e).strip().splitlines()[0]}") from e
    return True


def cluster_rows(todo: list[tuple[RunConfig, int]], address: str, backend: str = "loop", jobs: int = 1,
                 batch_size: int = 8, rays: str = "cpu", device: str = "cpu", rmp: str = "numpy",
                 **_) -> Iterator[dict]:
    """Rows of ``todo`` flown by Ray tasks (one CPU each): per episode (``loop``) or per batch of
    ``batch_size`` episodes (``batch``), each task's rows yielded as it finishes. Closing the iterator
    cancels the tasks still pending (and shuts down a Ray this call started)."""
    if not todo:
        return
    ray = _ray()
    from sim.eval.batch import chunks

    started = connect(address, jobs)
    pending: list = []
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(run_chunk)
        size = 1 if backend == "loop" else batch_size
        pending = [task.remote(backend, part, rays, device, rmp) for part in chunks(todo, size)]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield from ray.get(done[0])
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()
