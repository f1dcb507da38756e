"""Sweeps on a secured cluster: a real `dask scheduler` and `dask worker` with mutual TLS
(certificates made here with openssl), a sweep through `--scheduler tls://127.0.0.1:PORT`
with the certificate options completes; without the client's certificate, or with one the
cluster's CA did not sign, it is refused with one line, exit 2; a plain `tcp://` or `ws://`
(or a `wss://`) scheduler on another host is a one-line warning."""
from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path

import pytest

from cruisefmu.cli import main

from helpers.dask_processes import dask_processes

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl tool")


def openssl(*args, cwd):
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True)


@pytest.fixture(scope="module")
def certificates(tmp_path_factory) -> Path:
    """ca.pem (a CA made here), node.pem/node.key signed by it (scheduler, worker and
    client), made as docs/sweeps.md shows; intruder.pem/intruder.key (self-signed: another
    CA's)."""
    d = tmp_path_factory.mktemp("tls")
    (d / "ext.cnf").write_text("extendedKeyUsage=serverAuth,clientAuth\n")  # as docs/sweeps.md
    openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out", "ca.pem",
            "-days", "2", "-subj", "/CN=sweep CA", cwd=d)
    openssl("req", "-newkey", "rsa:2048", "-nodes", "-keyout", "node.key", "-out", "node.csr",
            "-subj", "/CN=sweep node", cwd=d)
    openssl("x509", "-req", "-in", "node.csr", "-CA", "ca.pem", "-CAkey", "ca.key",
            "-CAcreateserial", "-out", "node.pem", "-days", "2", "-extfile", "ext.cnf", cwd=d)
    openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "intruder.key", "-out",
            "intruder.pem", "-days", "2", "-subj", "/CN=intruder", cwd=d)
    return d


@pytest.fixture(scope="module")
def tls_cluster(certificates, tmp_path_factory):
    """`dask scheduler --protocol tls` and one `dask worker`, both with the CA and node
    certificate (so a client must show a certificate the CA signed); stopped afterwards."""
    tls = ["--tls-ca-file", certificates / "ca.pem", "--tls-cert", certificates / "node.pem",
           "--tls-key", certificates / "node.key"]
    with dask_processes(tmp_path_factory.mktemp("tls_logs"), workers=1, protocol="tls",
                        extra=tls) as address:
        yield address


@pytest.fixture()
def two_runs(tmp_path, fmu_dir) -> Path:
    """The shipped envelope sweep cut to two 1 s trim runs (both engines, 55 m/s, 1000 m)."""
    shutil.copytree(ROOT / "scenarios", tmp_path / "scenarios")
    shutil.copytree(fmu_dir, tmp_path / "fmus")
    path = tmp_path / "scenarios" / "sweeps" / "tls.toml"
    text = (ROOT / "scenarios" / "sweeps" / "envelope_trim.toml").read_text()
    text = text.replace('name = "envelope_trim"', 'name = "tls"')
    text = text.replace("grid = { start = 45.0, stop = 62.0, num = 18 }", "values = [55.0]")
    text = text.replace("grid = { start = 0.0, stop = 4000.0, num = 5 }", "values = [1000.0]")
    assert text.count("values = [") == 3
    path.write_text(text)
    return path


def _sweep(capsys, *argv):
    status = main(["sweep", *map(str, argv), "--quiet", "--connect-timeout", "20"])
    out, err = capsys.readouterr()
    return status, out, err


def test_a_sweep_runs_on_a_tls_cluster_with_the_certificate_options(two_runs, tls_cluster,
                                                                      certificates, tmp_path, capsys):
    c = certificates
    status, out, err = _sweep(capsys, two_runs, "--scheduler", tls_cluster, "--out", tmp_path / "o",
                              "--tls-ca-file", c / "ca.pem", "--tls-cert", c / "node.pem",
                              "--tls-key", c / "node.key")
    assert status == 0, err
    assert "2 runs: 2 completed, 0 failed" in out and "warning" not in err, (out, err)
    rows = (tmp_path / "o" / "summary.csv").read_text().splitlines()
    assert len(rows) == 3 and all(",completed," in r for r in rows[1:])


def test_without_the_options_dask_s_own_tls_configuration_is_used(two_runs, tls_cluster,
                                                                  certificates, tmp_path, capsys):
    import dask
    c = certificates
    with dask.config.set({"distributed.comm.tls.ca-file": str(c / "ca.pem"),
                          "distributed.comm.tls.client.cert": str(c / "node.pem"),
                          "distributed.comm.tls.client.key": str(c / "node.key")}):
        status, out, err = _sweep(capsys, two_runs, "--scheduler", tls_cluster,
                                  "--out", tmp_path / "o")
    assert status == 0 and "2 completed" in out, err
    assert '"tls": true' in (tmp_path / "o" / "sweep.json").read_text()


@pytest.mark.parametrize("client", ["no certificate", "another CA's certificate", "plain tcp"])
def test_a_client_the_cluster_does_not_know_is_refused_with_one_line(client, two_runs, tls_cluster,
                                                                     certificates, tmp_path, capsys):
    c = certificates
    options = {"no certificate": ["--scheduler", tls_cluster, "--tls-ca-file", c / "ca.pem"],
               "another CA's certificate": ["--scheduler", tls_cluster, "--tls-ca-file", c / "ca.pem",
                                            "--tls-cert", c / "intruder.pem",
                                            "--tls-key", c / "intruder.key"],
               "plain tcp": ["--scheduler", tls_cluster.replace("tls://", "tcp://")]}[client]
    started = time.monotonic()
    status, out, err = _sweep(capsys, two_runs, "--out", tmp_path / "o", *options)
    assert status == 2 and time.monotonic() - started < 20, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert "127.0.0.1" in lines[0] and ("certificate" in lines[0] or "TLS" in lines[0]), lines[0]
    assert not (tmp_path / "o" / "summary.csv").exists() or \
        len((tmp_path / "o" / "summary.csv").read_text().splitlines()) <= 1


@pytest.mark.parametrize("protocol", ["tcp", "ws", "wss"])
def test_a_plain_scheduler_on_another_host_warns_that_the_cluster_is_open(two_runs, tmp_path,
                                                                          capsys, protocol):
    """192.0.2.1 (TEST-NET-1) answers nobody: the warning, then the connect timeout. A
    WebSocket scheduler is warned as a TCP one (wss:// is encrypted, but the certificate
    options that let only the CA's clients in are for tls://)."""
    address = f"{protocol}://192.0.2.1:8786"
    status = main(["sweep", str(two_runs), "--scheduler", address,
                   "--connect-timeout", "0.5", "--quiet", "--out", str(tmp_path / "o")])
    lines = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(lines) == 2, lines
    assert "warning" in lines[0] and address in lines[0] and "can run code" in lines[0]
    assert "tls://" in lines[0] and "no Dask scheduler answered" in lines[1]


@pytest.mark.parametrize("argv, expected", [
    (["--tls-cert", "CERT"], "--tls-cert: only with --scheduler tls://"),
    (["--scheduler", "tcp://127.0.0.1:1", "--tls-ca-file", "CA"], "only with --scheduler tls://"),
    (["--scheduler", "tls://127.0.0.1:1", "--tls-ca-file", "MISSING", "--tls-cert", "CERT",
      "--tls-key", "KEY"], "--tls-ca-file MISSING: no such file"),
])
def test_certificate_options_are_checked_before_connecting(argv, expected, two_runs, certificates,
                                                          tmp_path, capsys):
    c = {"CERT": certificates / "node.pem", "KEY": certificates / "node.key",
         "CA": certificates / "ca.pem", "MISSING": tmp_path / "missing.pem"}
    argv = [str(c.get(a, a)) for a in argv]
    status = main(["sweep", str(two_runs), *argv, "--quiet", "--out", str(tmp_path / "o")])
    lines = capsys.readouterr().err.strip().splitlines()
    expected = expected.replace("MISSING", str(c["MISSING"]))
    assert status == 2 and len(lines) == 1 and expected in lines[0], lines
