"""Sweeps on Dask processes started as a user would (``dask scheduler``, ``dask worker``): a worker
killed with SIGKILL mid-sweep, a TLS scheduler; and the local clusters warplane starts listen on the
loopback interface only."""

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import types
from pathlib import Path

import pytest

from warplane import cli
from warplane.sweep import dask_runner as sweep_dask
from warplane.sweep import run_sweep

from test_sweep_dask import NEEDS_DASK, config, same_point_files, toml_text

ROOT = Path(__file__).resolve().parents[1]
DASK = Path(sys.executable).with_name("dask")       # the venv's `dask` command
LOOPBACK = "127.0.0.1"


def host_of(address: str) -> str:
    from distributed.comm import get_address_host

    return get_address_host(address)


def subprocess_env(**extra) -> dict:
    """This tree first on the path of every process started here (workers import warplane from it)."""
    env = dict(os.environ, **extra)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(ROOT / "tests")] + ([env["PYTHONPATH"]]
                                                                           if env.get("PYTHONPATH") else []))
    return env


def stop_processes(procs) -> None:
    """SIGKILL each process started here and its children (a nanny's worker process): test processes
    with nothing to save, and no graceful shutdown to wait for."""
    import psutil

    family = []
    for p in procs:
        try:
            family += psutil.Process(p.pid).children(recursive=True)
        except psutil.Error:
            pass
    for child in family:
        try:
            child.kill()
        except psutil.Error:
            pass
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.wait(timeout=30)
    psutil.wait_procs(family, timeout=10)


class Processes:
    """A `dask scheduler` and `dask worker` processes on 127.0.0.1, on ports the OS chooses (the
    scheduler's address is read from its --scheduler-file); logs under ``tmp``."""

    def __init__(self, tmp: Path):
        self.tmp, self.procs, self.clients = tmp, [], []

    def spawn(self, name: str, args) -> subprocess.Popen:
        log = open(self.tmp / f"{name}.log", "wb")
        p = subprocess.Popen([str(a) for a in args], stdout=log, stderr=subprocess.STDOUT, env=subprocess_env(),
                             start_new_session=True)
        log.close()
        self.procs.append(p)
        return p

    def log(self, name: str) -> str:
        return (self.tmp / f"{name}.log").read_text(errors="replace")

    def start(self, n_workers: int, tls: dict | None = None, timeout: float = 60.0):
        """Start the scheduler and ``n_workers`` workers (one single-threaded worker process each,
        under a nanny); returns (address, [worker Popen], a Client that saw them all)."""
        import distributed

        tls_args = [] if tls is None else ["--tls-ca-file", tls["ca"], "--tls-cert", tls["cert"], "--tls-key", tls["key"]]
        file = self.tmp / "scheduler.json"
        scheduler = self.spawn("scheduler", [DASK, "scheduler", "--host", LOOPBACK, "--port", 0,
                                             "--protocol", "tcp" if tls is None else "tls",
                                             "--dashboard-address", f"{LOOPBACK}:0", "--scheduler-file", file,
                                             "--idle-timeout", "600", *tls_args])
        t0 = time.monotonic()
        while True:
            try:
                address = json.loads(file.read_text())["address"]
                break
            except (OSError, ValueError, KeyError):
                assert scheduler.poll() is None, self.log("scheduler")
                assert time.monotonic() - t0 < timeout, "the scheduler did not start:\n" + self.log("scheduler")
                time.sleep(0.1)
        workers = [self.spawn(f"worker{i}", [DASK, "worker", address, "--host", LOOPBACK, "--nthreads", 1,
                                             "--nworkers", 1, "--no-dashboard", "--death-timeout", 60,
                                             "--local-directory", self.tmp / f"w{i}",
                                             "--preload", "warplane.sweep.dask_runner", *tls_args])
                   for i in range(n_workers)]
        security = None
        if tls is not None:
            security = distributed.security.Security(tls_ca_file=tls["ca"], tls_client_cert=tls["cert"],
                                                     tls_client_key=tls["key"], require_encryption=True)
        client = distributed.Client(address, timeout=timeout, security=security)
        self.clients.append(client)
        try:
            client.wait_for_workers(n_workers, timeout=timeout)
        except TimeoutError:
            pytest.fail("the workers did not start:\n" + "\n".join(self.log(f"worker{i}") for i in range(n_workers)))
        return address, workers, client

    def close(self) -> None:
        for c in self.clients:
            try:
                c.close(timeout=10)
            except Exception:
                pass
        stop_processes(self.procs)


@pytest.fixture
def dask_processes(tmp_path):
    pytest.importorskip("distributed", reason=NEEDS_DASK)
    if not DASK.is_file():
        pytest.skip(f"no dask command next to {sys.executable}")
    procs = Processes(tmp_path)
    try:
        yield procs
    finally:
        procs.close()


def run_cli(args, out_log: Path, env=None, timeout=240) -> subprocess.Popen:
    """`warplane ARGS` in a new process (``python -m warplane``), stderr and stdout into ``out_log``."""
    with open(out_log, "wb") as log:
        return subprocess.Popen([sys.executable, "-m", "warplane", *map(str, args)], stdout=log,
                                stderr=subprocess.STDOUT, env=env or subprocess_env(), start_new_session=True)


# four points of ~2 s each on a 2-core CPU, a checkpoint every 1000 steps
KILL_PARAMS = {"L": 20.0, "init_steps": 200}
KILL_SWEEP = {"V0": [2.0], "friction_ratio": [0.2, 1.0], "seeds": [0, 1]}
KILL_RUN = {"steps": 5000, "thermo_every": 500, "checkpoint_every": 1000}


@pytest.mark.slow
def test_external_scheduler_a_worker_killed_mid_sweep_every_point_is_still_computed(dask_processes, tmp_path):
    """`warplane sweep --scheduler tcp://...` on a `dask scheduler` with two `dask worker` processes;
    once a point is half-way (its batch checkpoint is written), the worker running it and its nanny
    are killed with SIGKILL.  The sweep still computes every point, on the worker left, with the
    in-process point files bit for bit; the client showed a bar over points with an ETA and the
    dashboard address."""
    import psutil

    ref = tmp_path / "ref"
    run_sweep(config(params=KILL_PARAMS, sweep=KILL_SWEEP, run=KILL_RUN), ref, progress=False)
    address, workers, client = dask_processes.start(2)
    path = tmp_path / "s.toml"
    path.write_text(toml_text(params=KILL_PARAMS, sweep=KILL_SWEEP, run=KILL_RUN))
    out, log = tmp_path / "o", tmp_path / "sweep.log"
    proc = run_cli(["sweep", path, "--out", out, "--scheduler", address], log)
    dask_processes.procs.append(proc)
    victim, t0 = None, time.monotonic()
    while victim is None:
        assert proc.poll() is None, log.read_text()
        assert time.monotonic() - t0 < 120, "no checkpoint was written:\n" + log.read_text()
        for ck in (out / "checkpoints").glob("*.npz") if (out / "checkpoints").is_dir() else ():
            for addr, keys in client.processing().items():
                if any(str(k).endswith(f"-{ck.stem}") for k in keys):
                    victim = addr, ck.stem
        time.sleep(0.05)
    addr, task = victim
    pid = client.run(os.getpid, workers=[addr])[addr]
    nanny = next(p for p in workers if pid in [c.pid for c in psutil.Process(p.pid).children()])
    assert client.processing()[addr], "the victim finished its task before the kill"
    os.kill(nanny.pid, signal.SIGKILL)
    os.kill(pid, signal.SIGKILL)
    assert not (out / "points" / f"{task.rsplit('+', 1)[0]}.json").exists()      # killed mid-task
    assert proc.wait(timeout=180) == 0, log.read_text()
    text = log.read_text()
    assert "Traceback" not in text and "warplane: error" not in text, text
    assert len(client.scheduler_info(n_workers=-1)["workers"]) == 1           # the killed one stayed dead
    same_point_files(ref, out)
    assert not list((out / "checkpoints").glob("*.npz"))
    # the client's progress over points (a log file: lines, warplane.progress) with its ETA before the end
    assert re.search(r"\b[1-3]/4 point\), \d+ s, .*~\d+ s left$", text, re.M), text
    assert re.search(r"100% \(4/4 point\)", text) and f"on the Dask scheduler {address}" in text, text
    assert re.search(r"dashboard http://127\.0\.0\.1:\d+/status", text), text


# ------------------------------------------------------------------------------------ loopback only
def reachable_ip() -> str | None:
    """This machine's address on its default route (not loopback), or None."""
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect(("10.255.255.255", 1))           # no packet is sent
            ip = s.getsockname()[0]
    except OSError:
        return None
    return None if ip.startswith("127.") else ip


def accepts(ip: str, port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(2)
        return s.connect_ex((ip, port)) == 0


@pytest.mark.slow
def test_local_cluster_listens_on_loopback_only(monkeypatch):
    """--scheduler local:N: the scheduler, every worker and nanny and the dashboard are on 127.0.0.1
    (as the client sees them), warplane asks for that explicitly, and none of their ports accepts a
    connection on this machine's other address (where a port open on all interfaces does)."""
    distributed = pytest.importorskip("distributed", reason=NEEDS_DASK)
    asked = []
    real = distributed.LocalCluster

    def spy(*args, **kwargs):
        asked.append(kwargs)
        return real(*args, **kwargs)

    monkeypatch.setattr(distributed, "LocalCluster", spy)
    with sweep_dask.connect("local:2") as client:
        info = client.scheduler_info(n_workers=-1)
        link = sweep_dask.dashboard_link(client)
        addresses = [info["address"]] + [a for w, d in info["workers"].items() for a in (w, d["nanny"])]
        assert len(info["workers"]) == 2 and len(addresses) == 5
        assert {host_of(a) for a in addresses} == {LOOPBACK}, addresses
        assert link is not None and re.fullmatch(r"http://127\.0\.0\.1:\d+/status", link), link
        ports = [int(a.rsplit(":", 1)[1]) for a in addresses] + [int(link.split(":")[2].split("/")[0])]
        assert all(accepts(LOOPBACK, p) for p in ports)
        ip = reachable_ip()
        if ip is not None:
            with socket.socket() as control:        # a port on all interfaces is reachable at ip
                control.bind(("0.0.0.0", 0))
                control.listen()
                assert accepts(ip, control.getsockname()[1])
            assert not [p for p in ports if accepts(ip, p)], (ip, ports)
    (kwargs,) = asked
    assert kwargs["host"] == LOOPBACK and kwargs["dashboard_address"] == f"{LOOPBACK}:0"
    assert kwargs.get("scheduler_port", 0) == 0 and kwargs["n_workers"] == 2


def test_local_cuda_cluster_is_asked_for_loopback(monkeypatch):
    """--scheduler local-cuda (here a stand-in dask_cuda, no GPU): LocalCUDACluster is asked for the
    loopback interface (host, free scheduler port, dashboard)."""
    pytest.importorskip("distributed", reason=NEEDS_DASK)
    asked = []

    class LocalCUDACluster:
        def __init__(self, *args, **kwargs):
            asked.append(kwargs)
            raise RuntimeError("a stand-in")

    monkeypatch.setitem(sys.modules, "dask_cuda", types.SimpleNamespace(LocalCUDACluster=LocalCUDACluster))
    monkeypatch.setattr(sweep_dask, "_check_local_cuda", lambda device, what: None)
    with pytest.raises(ValueError, match=r"local-cuda: the local Dask cluster did not start .*a stand-in"):
        with sweep_dask.connect("local-cuda", device="cuda"):
            pass
    (kwargs,) = asked
    assert kwargs["host"] == LOOPBACK and kwargs["dashboard_address"] == f"{LOOPBACK}:0"
    assert kwargs.get("scheduler_port", 0) == 0 and kwargs["threads_per_worker"] == 1


# ------------------------------------------------------------------------------------ TLS
def self_signed(tmp: Path) -> dict | None:
    """A self-signed certificate (its own CA) for 127.0.0.1, made with the openssl command."""
    openssl = shutil.which("openssl")
    if openssl is None:
        return None
    cert, key = tmp / "cert.pem", tmp / "key.pem"
    r = subprocess.run([openssl, "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", key, "-out", cert,
                        "-days", "2", "-subj", "/CN=127.0.0.1", "-addext", "subjectAltName=IP:127.0.0.1",
                        "-addext", "basicConstraints=critical,CA:TRUE"], capture_output=True)
    if r.returncode:
        return None
    return {"ca": str(cert), "cert": str(cert), "key": str(key)}


def tls_env(tls: dict) -> dict:
    """Dask's own configuration, as environment variables: what `distributed.Client` reads when it is
    given no ``security=`` (distributed.comm.tls.*, distributed.comm.require-encryption)."""
    return {"DASK_DISTRIBUTED__COMM__TLS__CA_FILE": tls["ca"], "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT": tls["cert"],
            "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY": tls["key"], "DASK_DISTRIBUTED__COMM__REQUIRE_ENCRYPTION": "True"}


@pytest.mark.slow
def test_tls_scheduler_with_certificates_from_dasks_config(dask_processes, tmp_path):
    """`warplane sweep --scheduler tls://...` on a TLS `dask scheduler` (self-signed certificates):
    without certificates the command says how to give them; with Dask's DASK_DISTRIBUTED__COMM__TLS__*
    environment variables it runs the sweep, the in-process point files bit for bit."""
    tls = self_signed(tmp_path)
    if tls is None:
        pytest.skip("no openssl command to make a certificate")
    address, _, _ = dask_processes.start(1, tls=tls)
    assert address.startswith("tls://127.0.0.1:")
    path = tmp_path / "s.toml"
    path.write_text(toml_text())
    code = run_cli(["sweep", path, "--out", tmp_path / "plain", "--scheduler", address, "-q"],
                   tmp_path / "plain.log").wait(timeout=120)
    text = (tmp_path / "plain.log").read_text()
    assert code == cli.EXIT_USAGE and "Traceback" not in text, text
    assert "TLS" in text and "DASK_DISTRIBUTED__COMM__TLS__CA_FILE" in text, text
    code = run_cli(["sweep", path, "--out", tmp_path / "o", "--scheduler", address, "-q"], tmp_path / "o.log",
                   env=subprocess_env(**tls_env(tls))).wait(timeout=180)
    assert code == 0, (tmp_path / "o.log").read_text()
    run_sweep(config(), tmp_path / "ref", progress=False)
    same_point_files(tmp_path / "ref", tmp_path / "o")
