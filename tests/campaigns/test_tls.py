"""Campaigns over mutual TLS, and the wrong side of TLS in one line (vscmg.campaigns.cluster).

The certificates are made here with the openssl command (a CA, and one certificate it signs for
the scheduler, the worker and the client alike); Dask's TLS settings reach the client through its
configuration's environment variables, as docs/studies.md says."""

import os
import shutil
import socket
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.slow

STUDY = ('name = "tls"\nper_run_figures = false\n[base]\nstop = 1.0\n[[variant]]\nname = "a"\n[[variant]]\n'
         'name = "b"\nset = { "Controller.k" = 300.0 }\n')


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _certificates(folder):
    openssl = shutil.which("openssl")
    if openssl is None:
        pytest.skip("the openssl command is not installed (it makes the test's certificates)")

    def run(*args):
        subprocess.run([openssl, *args], cwd=folder, check=True, capture_output=True)

    run("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out", "ca.pem", "-days", "2",
        "-subj", "/CN=vscmg-test-ca")
    run("req", "-newkey", "rsa:2048", "-nodes", "-keyout", "node.key", "-out", "node.csr", "-subj", "/CN=127.0.0.1")
    (folder / "ext.cnf").write_text("subjectAltName=IP:127.0.0.1,DNS:localhost\n")
    run("x509", "-req", "-in", "node.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial", "-out", "node.pem",
        "-days", "2", "-extfile", "ext.cnf")
    return {"ca": folder / "ca.pem", "cert": folder / "node.pem", "key": folder / "node.key"}


@pytest.fixture(scope="module")
def clusters(tmp_path_factory):
    """A TLS scheduler with one worker, and a plain scheduler, on 127.0.0.1."""
    dask = shutil.which("dask", path=os.path.dirname(sys.executable))
    if dask is None:
        pytest.skip("the 'dask' command is not installed")
    folder = tmp_path_factory.mktemp("tls")
    certs = _certificates(folder)
    tls = [f"--tls-ca-file={certs['ca']}", f"--tls-cert={certs['cert']}", f"--tls-key={certs['key']}"]
    secure, plain = _port(), _port()
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "cwd": folder}
    procs = [subprocess.Popen([dask, "scheduler", "--protocol", "tls", "--host", "127.0.0.1", "--port", str(secure),
                               "--no-dashboard", *tls], **quiet),
             subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(plain), "--no-dashboard"],
                              **quiet)]
    try:
        time.sleep(2.0)
        procs.append(subprocess.Popen([dask, "worker", f"tls://127.0.0.1:{secure}", "--nthreads", "1",
                                       "--no-dashboard", "--local-directory", str(folder / "worker"), *tls], **quiet))
        env = {**os.environ, "DASK_DISTRIBUTED__COMM__TLS__CA_FILE": str(certs["ca"]),
               "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT": str(certs["cert"]),
               "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY": str(certs["key"])}
        yield {"secure": f"tls://127.0.0.1:{secure}", "plain": f"tcp://127.0.0.1:{plain}", "env": env}
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def _study(tmp_path, clusters, scheduler, env=None):
    (tmp_path / "tls.toml").write_text(STUDY)
    started = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "vscmg", "study", "tls.toml", "--ssp", str(clusters["ssp"]),
                           "--out", "out", "--scheduler", scheduler, "-q"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300, env=env)
    return done, time.monotonic() - started


@pytest.fixture
def on(clusters, system_ssp):
    return {**clusters, "ssp": system_ssp}


def test_a_campaign_runs_over_mutual_tls(on, tmp_path):
    done, _ = _study(tmp_path, on, on["secure"], on["env"])
    assert done.returncode == 0, done.stderr
    assert "2 of 2 runs finished" in done.stderr


@pytest.mark.parametrize("side, words", [
    ("plain client, TLS scheduler", "speaks TLS: give tls://127.0.0.1:"),
    ("TLS address, no settings", "a TLS address, and Dask has no TLS settings for this client"),
    ("TLS client, plain scheduler", "no TLS handshake with 127.0.0.1:"),
])
def test_the_wrong_side_of_tls_is_one_line_within_seconds(on, tmp_path, side, words):
    scheduler, env = {"plain client, TLS scheduler": (on["secure"].replace("tls://", "tcp://"), None),
                      "TLS address, no settings": (on["secure"], {k: v for k, v in os.environ.items()
                                                                  if not k.startswith("DASK_DISTRIBUTED__COMM__TLS")}),
                      "TLS client, plain scheduler": (on["plain"].replace("tcp://", "tls://"), on["env"])}[side]
    done, seconds = _study(tmp_path, on, scheduler, env)
    assert done.returncode == 2 and seconds < 5.0 + 10.0  # 5 s of the scheduler's, the rest interpreter start-up
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], lines
    assert not (tmp_path / "out").exists()
