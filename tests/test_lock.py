"""The folder lock (jointlab.io.lock): portable, never written through a link, held by the whole
family of processes of its command, refusing folders inside a held one, for any valid name."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from jointlab.errors import ConfigError
from jointlab.io.lock import lock_folder, lock_path

PY = sys.executable


def _holder_process(folder: Path, ready: Path) -> subprocess.Popen:
    """Another process that holds ``folder``'s lock until killed."""
    code = textwrap.dedent(f"""
        import time
        from pathlib import Path
        from jointlab.io.lock import lock_folder
        held = lock_folder({str(folder)!r}, "run")
        Path({str(ready)!r}).write_text("ready")
        time.sleep(60)
    """)
    proc = subprocess.Popen([PY, "-c", code])
    deadline = time.monotonic() + 30
    while not ready.exists():
        assert proc.poll() is None, "the holder process died"
        assert time.monotonic() < deadline, "the holder did not take its lock"
        time.sleep(0.05)
    return proc


def test_the_cli_imports_and_locks_where_fcntl_does_not_exist(tmp_path):
    code = textwrap.dedent(f"""
        import sys, warnings
        sys.modules["fcntl"] = None
        warnings.simplefilter("error")
        import jointlab.cli.main
        from jointlab.errors import ConfigError
        from jointlab.io.lock import lock_folder
        first = lock_folder({str(tmp_path / "out")!r}, "run")
        try:
            lock_folder({str(tmp_path / "out")!r}, "plot")
        except ConfigError as exc:
            print("refused:", exc)
        first.release()
        again = lock_folder({str(tmp_path / "out")!r}, "run")
        again.release()
        print("ok")
    """)
    done = subprocess.run([PY, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "refused: --out:" in done.stdout and "being written by another jointlab command" in done.stdout
    assert done.stdout.strip().endswith("ok")
    assert done.stderr == ""


@pytest.fixture
def victim(tmp_path) -> Path:
    """A file (text "precious") that a planted lock link points at."""
    path = tmp_path / "victim.txt"
    path.write_text("precious\n")
    return path


@pytest.mark.parametrize("plant, match", [(os.symlink, r"--out: cannot lock .*symbolic link"),
                                          (os.link, r"not a plain file of its own \(2 names\)")], ids=["symlink", "hard link"])
def test_a_link_planted_at_the_lock_path_is_refused_and_its_target_never_written(tmp_path, victim, plant, match):
    out = tmp_path / "out"
    plant(victim, lock_path(out))
    with pytest.raises(ConfigError, match=match):
        lock_folder(out, "run")
    assert victim.read_text() == "precious\n"


def test_a_dangling_symlink_at_the_lock_path_is_refused_and_creates_nothing(tmp_path):
    out = tmp_path / "out"
    target = tmp_path / "created-through-link"  # a file that writing through the link would create
    os.symlink(target, lock_path(out))
    with pytest.raises(ConfigError, match="symbolic link"):
        lock_folder(out, "run")
    assert not target.exists()


def test_the_cli_refuses_a_planted_lock_link_with_one_line_and_exit_2(tmp_path, victim):
    from jointlab.cli.main import main

    run_folder = tmp_path / "runs" / "exp"
    run_folder.mkdir(parents=True)
    os.symlink(victim, lock_path(run_folder))
    assert main(["report", str(run_folder)]) == 2
    assert victim.read_text() == "precious\n"


def test_a_folder_inside_a_folder_another_command_holds_is_refused(tmp_path):
    outer = tmp_path / "outer"
    outer.mkdir()
    proc = _holder_process(outer, tmp_path / "ready")
    try:
        with pytest.raises(ConfigError, match=r"--out: .*sub.* is inside .*outer.*, which is being written by another "
                                              r"jointlab command \(pid \d+: jointlab run\)"):
            lock_folder(outer / "exp" / "sub", "run")
        assert not (outer / "exp").exists()
    finally:
        proc.kill()
        proc.wait()
    # once the holder is gone (killed: the kernel dropped its lock) the folder is free
    with lock_folder(outer / "exp" / "sub", "run"):
        pass


def test_this_commands_own_nested_locks_are_allowed(tmp_path):
    with lock_folder(tmp_path / "out", "run") as outer, lock_folder(tmp_path / "out" / "exp", "run") as inner:
        assert outer.held and inner.held
        with pytest.raises(ConfigError, match="being written by another jointlab command"):
            lock_folder(tmp_path / "out" / "exp", "plot")
    assert not lock_path(tmp_path / "out").exists() and not lock_path(tmp_path / "out" / "exp").exists()


def test_a_folder_name_at_the_length_limit_can_be_locked(tmp_path):
    long_a = tmp_path / ("a" * 245)
    long_b = tmp_path / ("a" * 244 + "b")
    long_a.mkdir()
    long_b.mkdir()
    paths = {lock_path(long_a), lock_path(long_b)}
    assert len(paths) == 2, "two long names share a lock file"
    for p in paths:
        assert len(os.fsencode(p.name)) <= 255 and p.parent == tmp_path
    with lock_folder(long_a, "run"):
        with pytest.raises(ConfigError, match="being written by another jointlab command"):
            lock_folder(long_a, "video")
        with lock_folder(long_b, "run"):
            pass


def test_render_workers_die_with_their_killed_command_and_publish_nothing(tmp_path):
    """A command killed by SIGKILL (no handler runs) leaves no worker alive to publish."""
    (tmp_path / "slowtask.py").write_text(textwrap.dedent("""
        import os, time
        from pathlib import Path
        from jointlab.io.outputs import atomic_write_text
        def task(folder):
            Path(folder, f"worker-{os.getpid()}.pid").write_text(str(os.getpid()))
            time.sleep(4.0)
            atomic_write_text(Path(folder) / "video.mp4", "published late")
    """))
    out = tmp_path / "out"
    out.mkdir()
    code = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {str(tmp_path)!r})
        from jointlab.viz.workers import worker_pool
        import slowtask
        with worker_pool(2) as pool:
            futures = [pool.submit(slowtask.task, {str(out)!r}) for _ in range(2)]
            time.sleep(60)
    """)
    proc = subprocess.Popen([PY, "-c", code])
    deadline = time.monotonic() + 60
    while len(list(out.glob("worker-*.pid"))) < 2:
        assert proc.poll() is None and time.monotonic() < deadline, "the workers did not start"
        time.sleep(0.05)
    pids = [int(p.read_text()) for p in out.glob("worker-*.pid")]
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 3.0
    alive = pids
    while alive and time.monotonic() < deadline:
        alive = [pid for pid in pids if _alive(pid)]
        time.sleep(0.05)
    assert not alive, f"workers {alive} outlived their command"
    time.sleep(4.5)  # past the moment the tasks would have published
    assert not (out / "video.mp4").exists()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie (exited, not yet reaped by init) is not alive
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def test_a_run_into_a_sub_folder_of_a_held_folder_is_refused_and_creates_nothing(tmp_path, capsys):
    from jointlab.cli.main import main

    from conftest import EXPERIMENTS

    held = tmp_path / "held"
    (held / "regulation").mkdir(parents=True)
    proc = _holder_process(held / "regulation", tmp_path / "ready")
    try:
        capsys.readouterr()
        code = main(["run", str(EXPERIMENTS / "regulation.toml"), "--controllers", "pd", "--out",
                     str(held / "regulation" / "nested"), "--no-video"])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1, err
        assert "is inside" in err and "being written by another jointlab command (pid" in err
        assert sorted(p.name for p in (held / "regulation").iterdir()) == []
    finally:
        proc.kill()
        proc.wait()
