"""Campaign process hygiene: workers die with their parent, one campaign per folder, Ctrl-C
stops within 2 s with the resume command and no worker traceback, failed runs exit 1."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ugvnet.cli.app import main
from ugvnet.experiments.runner import folder_lock

SLOW = """
name = "slow"
seed = 3
duration_s = 20.0
protocols = ["aodv"]
simulator = "ugvnet.experiments.synthetic:run"
[sweep]
n_nodes = [10]
distributions = 1
pairs = 8
"""

FAILING = """
name = "failing"
seed = 3
duration_s = 20.0
protocols = ["aodv"]
simulator = "ugvnet_test_failing:run"
[sweep]
n_nodes = [10]
distributions = 1
pairs = 3
"""

FAILING_MODULE = """
def run(spec):
    if spec.coordinates[2] == 1:  # (N, distribution, pair, protocol)
        raise RuntimeError("this run fails on purpose")
    return {"pdr": 1.0, "sent": 1, "received": 1}
"""


def start(tmp_path: Path, *args: str, delay_s: float = 30.0) -> subprocess.Popen:
    env = {
        **os.environ,
        "UGVNET_SYNTHETIC_DELAY_S": str(delay_s),
        "PYTHONPATH": os.pathsep.join([str(tmp_path), *sys.path]),
    }
    return subprocess.Popen(
        [sys.executable, "-m", "ugvnet.cli.app", *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def group_members(pgid: int) -> set[int]:
    """PIDs of the live processes of process group ``pgid`` (Linux /proc)."""
    members = set()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if fields[0] != "Z" and int(fields[2]) == pgid:
            members.add(int(entry.name))
    return members


def wait_for(condition, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.05)
    return condition()


needs_proc = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")


@needs_proc
def test_workers_die_when_the_campaign_process_is_killed(tmp_path) -> None:
    cfg = tmp_path / "slow.toml"
    cfg.write_text(SLOW)
    proc = start(tmp_path, "campaign", "run", str(cfg), "--out", str(tmp_path / "o"), "--jobs", "2")
    # parent + forkserver + resource tracker + 2 workers
    assert wait_for(lambda: len(group_members(proc.pid)) >= 4, 60), group_members(proc.pid)
    time.sleep(0.5)  # let the workers start their (30 s) runs
    os.kill(proc.pid, signal.SIGKILL)  # the parent only, as a crash or the OOM killer would
    proc.wait()  # reap it (do not read its pipes: surviving workers would keep them open)
    gone = wait_for(lambda: not group_members(proc.pid), 5.0)
    leftover = group_members(proc.pid)
    for pid in leftover:  # never leave a stray process behind, even when the test fails
        os.kill(pid, signal.SIGKILL)
    proc.communicate()
    assert gone, leftover


@needs_proc
def test_ctrl_c_stops_within_2_s_and_prints_the_resume_command(tmp_path) -> None:
    cfg = tmp_path / "slow.toml"
    cfg.write_text(SLOW)
    proc = start(tmp_path, "campaign", "run", str(cfg), "--out", str(tmp_path / "o"), "--jobs", "2")
    assert wait_for(lambda: len(group_members(proc.pid)) >= 4, 60)
    time.sleep(1.0)
    sent = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal does: the whole foreground group
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        raise
    elapsed = time.monotonic() - sent
    gone = wait_for(lambda: not group_members(proc.pid), 5.0)
    leftover = group_members(proc.pid)
    for pid in leftover:
        os.kill(pid, signal.SIGKILL)
    _, err = proc.communicate()
    assert proc.returncode == 130, err
    assert elapsed < 2.0, elapsed
    assert "resume with: ugvnet campaign run" in " ".join(err.split())
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert gone, leftover


def test_a_second_campaign_on_the_same_folder_is_refused_with_the_holders_pid(
    tmp_path, capsys
) -> None:
    out = tmp_path / "o"
    with folder_lock(out), pytest.raises(SystemExit) as info:
        main(["campaign", "run", "quick", "--out", str(out), "--jobs", "1", "--no-report"])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"PID {os.getpid()}" in err
    with folder_lock(out):  # released on exit: the next campaign may take it
        pass


def test_a_campaign_with_failed_runs_exits_1_with_the_count(tmp_path, monkeypatch, capsys):
    (tmp_path / "ugvnet_test_failing.py").write_text(FAILING_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    cfg = tmp_path / "failing.toml"
    cfg.write_text(FAILING)
    out = tmp_path / "o"
    with pytest.raises(SystemExit) as info:
        main(["campaign", "run", str(cfg), "--out", str(out), "--jobs", "1", "--no-report"])
    assert info.value.code == 1
    err = capsys.readouterr().err
    assert "1 of 3 runs failed" in err and "Traceback" not in err


def test_workers_freeze_the_preloaded_modules_and_collect_young_garbage_less_often() -> None:
    import gc

    from ugvnet.experiments.backends import WORKER_GC_THRESHOLD, stop_pool, worker_pool

    pool = worker_pool(1)
    try:
        threshold = pool.submit(gc.get_threshold).result(timeout=120)
        frozen = pool.submit(gc.get_freeze_count).result(timeout=120)
    finally:
        stop_pool(pool, finished=True)
    # the older generations keep this interpreter's thresholds; only the young one waits longer
    assert threshold == (WORKER_GC_THRESHOLD, *gc.get_threshold()[1:])
    assert frozen > 10_000  # the simulator's modules, preloaded by the forkserver


def test_dask_workers_get_the_same_garbage_collector_setup_as_pool_workers() -> None:
    import gc

    pytest.importorskip("dask.distributed", reason="needs ugvnet[dask]")
    from ugvnet.experiments.backends import WORKER_GC_THRESHOLD, DaskBackend

    backend = DaskBackend("local:1")
    try:
        client = backend._client  # the backend's own cluster: ask its worker directly
        threshold = client.submit(gc.get_threshold, pure=False).result(timeout=120)
        frozen = client.submit(gc.get_freeze_count, pure=False).result(timeout=120)
    finally:
        backend.close()
    assert threshold == (WORKER_GC_THRESHOLD, *gc.get_threshold()[1:])
    assert frozen > 10_000  # a Dask worker's loaded modules (distributed alone is ~1e5)


QUICK = SLOW.replace("pairs = 8", "pairs = 2")


def run_script(tmp_path: Path, body: str) -> subprocess.CompletedProcess:
    script = tmp_path / "start_campaign.py"
    script.write_text(body)
    env = {**os.environ, "UGVNET_SYNTHETIC_DELAY_S": "0", "PYTHONPATH": os.pathsep.join(sys.path)}
    return subprocess.run(
        [sys.executable, str(script)],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )


def test_a_script_starting_workers_outside_the_main_guard_is_refused_before_any_worker(
    tmp_path,
) -> None:
    """Without ``if __name__ == "__main__":`` every forkserver worker would re-run the
    script (it printed its first line three times and died with BrokenProcessPool)."""
    (tmp_path / "quick.toml").write_text(QUICK)
    done = run_script(
        tmp_path,
        "from ugvnet.cli.app import main\n"
        "print('top level ran')\n"
        "main(['campaign', 'run', 'quick.toml', '--out', 'o', '--jobs', '2', '--no-report'])\n",
    )
    assert done.returncode == 2, done.stderr
    assert done.stdout.count("top level ran") == 1
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("ugvnet: error: script: ")
    assert "start_campaign.py, line 3" in last and '__name__ == "__main__"' in last
    assert "Traceback" not in done.stderr


def test_the_same_script_under_the_main_guard_runs_its_campaign(tmp_path) -> None:
    (tmp_path / "quick.toml").write_text(QUICK)
    done = run_script(
        tmp_path,
        "from ugvnet.cli.app import main\n"
        "def start():\n"
        "    main(['campaign', 'run', 'quick.toml', '--out', 'o', '--jobs', '2', '--no-report'])\n"
        "if '__main__' == __name__:\n"
        "    start()\n",
    )
    assert done.returncode == 0, done.stderr
    assert "2 runs (0 already stored, 2 executed, 0 failed)" in " ".join(
        (done.stdout + done.stderr).split()
    )


def test_the_unguarded_line_is_the_top_level_statement_that_led_to_the_pool(tmp_path) -> None:
    done = run_script(
        tmp_path,
        "from ugvnet.experiments.backends import unguarded_main_line\n"
        "def where():\n"
        "    found = unguarded_main_line()\n"
        "    print(None if found is None else found[1])\n"
        "where()\n"  # line 5: top level, unguarded
        "for _ in range(1):\n"  # line 6: a compound statement, unguarded
        "    where()\n"
        "if __name__ == '__main__':\n"
        "    where()\n"
        "if __name__ != '__main__':\n"  # line 10: not the guard
        "    pass\n"
        "else:\n"
        "    where()\n",
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["5", "6", "None", "10"]
