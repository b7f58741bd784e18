"""The simulation worker pool (``backend.services.workers``) on asyncio and on uvloop."""

from __future__ import annotations

import asyncio
import os
import signal

import pytest

from backend.services.workers import ProcessWorkerPool, WorkerDied


def square_with_pid(x: int) -> tuple[int, int]:
    return x * x, os.getpid()


def big_answer(n: int) -> bytes:
    return bytes(range(256)) * (n // 256)


def fail(message: str) -> None:
    raise ValueError(message)


def exit_at_start() -> None:
    os._exit(3)


async def until(condition, poll_s: float = 0.01) -> None:
    """Return once ``condition()`` holds (bound it with ``asyncio.wait_for``)."""
    while not condition():
        await asyncio.sleep(poll_s)


def loops():
    yield pytest.param(asyncio.run, id="asyncio")
    try:
        import uvloop
    except ImportError:  # pragma: no cover - uvloop is optional
        return
    yield pytest.param(uvloop.run, id="uvloop")


@pytest.mark.parametrize("run", list(loops()))
def test_tasks_results_errors_and_large_messages(run):
    async def main():
        pool = ProcessWorkerPool(2)
        pool.start()
        await asyncio.wait_for(pool.wait_ready(), 60)
        try:
            results = await asyncio.gather(*(pool.run(square_with_pid, i) for i in range(40)))
            assert [r[0] for r in results] == [i * i for i in range(40)]
            assert {r[1] for r in results} <= set(pool.pids) and os.getpid() not in pool.pids
            blobs = await asyncio.gather(*(pool.run(big_answer, 1 << 20) for _ in range(4)))
            assert all(b == bytes(range(256)) * 4096 for b in blobs)  # 1 MB answers (> pipe buffer)
            with pytest.raises(ValueError, match="no good"):
                await pool.run(fail, "no good")
            assert (await pool.run(square_with_pid, 3))[0] == 9  # the worker survives an exception
        finally:
            await pool.close()

    run(main())


@pytest.mark.parametrize("run", list(loops()))
def test_a_killed_worker_fails_its_task_and_is_replaced(run):
    async def main():
        pool = ProcessWorkerPool(1)
        pool.start()
        await asyncio.wait_for(pool.wait_ready(), 60)
        try:
            (pid,) = pool.pids
            task = asyncio.ensure_future(pool.run(asyncio_sleep_then, 5.0))
            await asyncio.wait_for(until(lambda: pool.busy > 0), 30)  # the task has reached the worker
            os.kill(pid, signal.SIGKILL)
            with pytest.raises(WorkerDied, match="died"):
                await asyncio.wait_for(task, 30)
            assert (await asyncio.wait_for(pool.run(square_with_pid, 4), 60))[0] == 16
            assert pool.pids != [pid]
        finally:
            await pool.close()

    run(main())


def asyncio_sleep_then(seconds: float) -> None:
    import time

    time.sleep(seconds)


def test_workers_that_cannot_start_make_the_pool_give_up():
    async def main():
        pool = ProcessWorkerPool(1, initializer=exit_at_start)
        pool.start()
        with pytest.raises(WorkerDied, match="before they are ready"):
            await asyncio.wait_for(pool.run(square_with_pid, 2), 60)
        assert pool.failure and "exit code 3" in pool.failure
        await pool.close()

    asyncio.run(main())
