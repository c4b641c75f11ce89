"""The campaign's own edges: where its results go, the cluster it is given, how many workers, a
second campaign into the same folder.  Each mistake is one line, exit status 2, nothing written."""

import socket
import threading
import time

import pytest

STUDY = 'name = "mini"\nper_run_figures = false\n[base]\nstop = {stop}\n'


def closed_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.fixture
def impostor():
    """A local server that answers anything with bytes that are not Dask's protocol."""
    server = socket.socket()
    server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    server.bind(("127.0.0.1", 0))
    server.listen()
    server.settimeout(0.2)
    stop = threading.Event()

    def serve():
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except OSError:
                continue
            with conn:
                conn.sendall(b"\xff" * 64 + b"HTTP/1.0 200 OK\r\n\r\nnot dask")
    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    yield server.getsockname()[1]
    stop.set()
    thread.join(2)
    server.close()


@pytest.fixture
def silent():
    """A local server that accepts connections and never says anything."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    yield server.getsockname()[1]
    server.close()


def probe(command, system_ssp, *args, out="out", stop=1.0):
    study = command.cwd / "mini.toml"
    study.write_text(STUDY.format(stop=stop))
    t0 = time.monotonic()
    done = command.run("study", study, "--ssp", system_ssp, "--out", command.cwd / out, *args, timeout=300)
    return done, time.monotonic() - t0


@pytest.mark.parametrize("args, words, seconds", [
    (["--scheduler", "nonsense"], "--scheduler 'nonsense': not a Dask scheduler address (expected tcp://HOST:PORT", 30),
    (["--scheduler", "tcp://127.0.0.1:{closed}"], "cannot connect to 127.0.0.1:{closed} (Connection refused); is "
     "a Dask scheduler running there?", 10),
    (["--scheduler", "tcp://127.0.0.1:{impostor}"], "127.0.0.1:{impostor} answered, but not as a Dask scheduler", 15),
    (["--scheduler", "tcp://127.0.0.1:{silent}"], "127.0.0.1:{silent} answered, but not as a Dask scheduler within "
     "5 s (no answer)", 15),
    (["--workers", "-1"], "--workers must be at least 1, got -1", 30),
    (["--workers", "0"], "--workers must be at least 1, got 0", 30),
])
@pytest.mark.slow
def test_a_wrong_cluster_is_one_line_and_writes_nothing(command, system_ssp, impostor, silent, args, words, seconds):
    ports = {"closed": closed_port(), "impostor": impostor, "silent": silent}
    args = [a.format(**ports) for a in args]
    done, took = probe(command, system_ssp, *args)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vscmg: error: ") and words.format(**ports) in lines[0], lines
    assert took < seconds, took
    assert not (command.cwd / "out").exists()


@pytest.mark.parametrize("target, words", [
    ("a-file", "'{cwd}/a-file' is a file, not a folder"),
    ("a-file/sub", "cannot create '{cwd}/a-file/sub': '{cwd}/a-file' is a file, not a folder"),
    ("/proc/vscmg-cannot-be-here", "cannot use '/proc/vscmg-cannot-be-here'"),
])
@pytest.mark.slow
def test_an_unusable_out_is_one_line(command, system_ssp, target, words):
    (command.cwd / "a-file").write_text("not a folder")
    done, _ = probe(command, system_ssp, out=target)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and words.format(cwd=command.cwd) in lines[0], lines
    assert (command.cwd / "a-file").read_text() == "not a folder"


@pytest.mark.slow
def test_more_workers_than_cores_are_reduced_and_said(command, system_ssp):
    import os

    done, _ = probe(command, system_ssp, "--workers", "1000", "--quiet")
    assert done.returncode == 0, done.stderr
    cores = os.cpu_count()
    assert f"vscmg: warning: --workers 1000 reduced to {cores}, the cores of this machine" in done.stderr
    assert command.leftovers() == []  # Dask's scratch space and the workers' file copies were removed


@pytest.mark.slow
def test_a_second_study_into_the_same_folder_stops_at_once(command, system_ssp):
    study = command.cwd / "long.toml"
    study.write_text(STUDY.format(stop=300.0))
    first = command.start("study", study, "--ssp", system_ssp, "--out", command.cwd / "out", "--workers", "1")
    try:
        deadline = time.time() + 120
        while not (command.cwd / "out" / ".vscmg.lock").exists():
            assert first.poll() is None and time.time() < deadline, first.communicate()
            time.sleep(0.1)
        done = command.run("study", study, "--ssp", system_ssp, "--out", command.cwd / "out", timeout=60)
        assert done.returncode == 2
        assert f"is being written by another vscmg run (process {first.pid})" in done.stderr
        assert len(done.stderr.strip().splitlines()) == 1
    finally:
        first.kill()
        first.communicate()
