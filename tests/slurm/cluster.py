#!/usr/bin/env python3
"""A real single-node Slurm cluster in a temporary folder, for tests.

Starts munged, slurmctld and slurmd (Debian 12's slurm-wlm and munge, installed by
scripts/install-deps.sh) with every file they write inside one folder: the munge key, socket, pid,
log and seed files, slurm.conf, the controller's state, the node's spool, the daemons' logs. Ports
are chosen free, the cluster and node names carry a random suffix, and the daemons are stopped by
their own process ids, so two clusters (two test runs) can live side by side and nothing of the
machine's own Slurm or munge set-up is used or changed.

As a module:

    with SlurmCluster() as cluster:           # or SlurmCluster(folder), cluster.start() / .stop()
        subprocess.run(["sbatch", "--wait", "--array=0-3", "--wrap", "true"], env=cluster.env(), check=True)

From the shell (the daemons outlive the command; `stop` reads their ids from FOLDER/cluster.json):

    tests/slurm/cluster.py start FOLDER       # prints `export SLURM_CONF=FOLDER/slurm.conf`
    eval "$(tests/slurm/cluster.py env FOLDER)"; sbatch --wait --array=0-3 --wrap true
    tests/slurm/cluster.py stop FOLDER

Clients find the cluster through SLURM_CONF alone: the munge socket is named in slurm.conf
(AuthInfo=socket=...), which is where Slurm's auth/munge and cred/munge plugins read it from.
Needs root (SlurmUser=root, SlurmdUser=root; slurmd starts every job as its submitter).
Standard library only.
"""

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time

DAEMONS = ("munged", "slurmctld", "slurmd")
TOOLS = ("sbatch", "squeue", "sinfo", "scontrol", "scancel")


class ClusterError(RuntimeError):
    """The cluster could not be started (the message carries the daemons' logs) or is unusable."""


def missing_programs():
    """The Slurm and munge programs that are not installed (empty when a cluster can be started)."""
    found = []
    for name in DAEMONS + TOOLS:
        if shutil.which(name) is None and not os.path.exists(os.path.join("/usr/sbin", name)):
            found.append(name)
    return found


def _program(name):
    return shutil.which(name) or os.path.join("/usr/sbin", name)


def _free_ports(count):
    """`count` distinct TCP ports that are free on this machine now (bound and released at once)."""
    sockets, ports = [], []
    try:
        for _ in range(count):
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            s.bind(("", 0))
            sockets.append(s)
            ports.append(s.getsockname()[1])
    finally:
        for s in sockets:
            s.close()
    return ports


def _memory_mib():
    """RealMemory for the node: a bit below what is available now (slurmd refuses a node whose
    configured memory exceeds what it finds)."""
    available = None
    with open("/proc/meminfo") as f:
        for line in f:
            if line.startswith("MemAvailable:"):
                available = int(line.split()[1]) // 1024
    if available is None:
        return 1024
    return max(256, int(available * 0.8))


def _tail(path, lines=40):
    try:
        with open(path, errors="replace") as f:
            text = f.read().splitlines()
    except OSError as e:
        return f"    ({path}: {e.strerror})"
    return "\n".join("    " + l for l in text[-lines:]) or f"    ({path} is empty)"


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    # A zombie (our own child not yet reaped) counts as gone.
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


class SlurmCluster:
    """One node (this machine, all its CPUs), one partition `debug` (the default)."""

    def __init__(self, folder=None, cpus=None, keep=False, min_job_age=120, requeue_delay=5):
        """folder: where everything lives (a new temporary folder when None; removed by stop()
        unless it was given or keep is set). cpus: the node's CPUs (default: this machine's count;
        more than that oversubscribes, through SlurmdParameters=config_overrides).
        requeue_delay: seconds a requeued job waits before it may start again (Slurm ties it to
        the credential lifetime, AuthInfo cred_expire, 120 s by default)."""
        self._own_folder = folder is None
        self.folder = os.path.abspath(folder or tempfile.mkdtemp(prefix="btf-slurm-"))
        self.cpus = cpus or os.cpu_count() or 1
        self.keep = keep
        self.min_job_age = min_job_age
        self.requeue_delay = requeue_delay
        suffix = secrets.token_hex(3)
        self.cluster_name = "btf" + suffix
        self.node_name = "btfnode" + suffix
        self.partition = "debug"
        self.pids = {}
        self._procs = {}
        self.started_in = None

    # paths ---------------------------------------------------------------------------------------
    def path(self, *parts):
        return os.path.join(self.folder, *parts)

    @property
    def conf(self):
        return self.path("slurm.conf")

    @property
    def munge_socket(self):
        return self.path("munge", "munge.socket")

    def env(self, base=None):
        """The environment for Slurm's client commands (and anything that calls them)."""
        env = dict(os.environ if base is None else base)
        env["SLURM_CONF"] = self.conf
        for k in ("SLURM_JOB_ID", "SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_JOB_ID"):
            env.pop(k, None)
        return env

    # start / stop --------------------------------------------------------------------------------
    def start(self, timeout=60):
        """Writes the configuration, starts the three daemons and waits until the node is idle.
        Raises ClusterError (with the daemons' logs) when any of that fails; whatever started is
        stopped again then."""
        missing = missing_programs()
        if missing:
            raise ClusterError("not installed: " + ", ".join(missing) + " (scripts/install-deps.sh installs them)")
        if os.geteuid() != 0:
            raise ClusterError("the test cluster runs its daemons as root (SlurmUser=root); run as root")
        t0 = time.monotonic()
        for d in ("munge", "state", "spool", "log", "run"):
            os.makedirs(self.path(d), exist_ok=True)
        # munged wants its socket's folders searchable by all (the key file itself is 0600).
        os.chmod(self.folder, 0o711)
        os.chmod(self.path("munge"), 0o711)
        self._write_munge_key()
        self._write_conf()
        try:
            self._start_munged()
            self._spawn("slurmctld", [_program("slurmctld"), "-D", "-f", self.conf, "-i"])
            self._wait_for(self._controller_up, timeout, "slurmctld to answer `scontrol ping`")
            self._spawn("slurmd", [_program("slurmd"), "-D", "-f", self.conf, "-N", self.node_name])
            self._wait_for(self._node_idle, timeout, f"node {self.node_name} to be idle in sinfo")
        except BaseException:
            self.stop(remove=False)
            raise
        self.started_in = time.monotonic() - t0
        self._save_state()
        return self

    def stop(self, remove=None):
        """Cancels every job of this cluster, stops the daemons by their process ids (TERM, then
        KILL after 10 s) and removes the folder if this object made it (and keep is not set)."""
        if self.pids.get("slurmctld") and _alive(self.pids["slurmctld"]):
            self._run(["scancel", "--full", "--quiet", "--user", str(os.geteuid())], check=False, timeout=15)
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline:
                q = self._run(["squeue", "-h", "-o", "%i", "-t", "R,CG,S"], check=False, timeout=15)
                if q.returncode != 0 or not q.stdout.strip():
                    break
                time.sleep(0.3)
        for name in ("slurmd", "slurmctld", "munged"):
            pid = self.pids.get(name)
            if pid:
                self._terminate(pid)
        self._kill_leftover_steps()
        self.pids = {}
        if remove is None:
            remove = self._own_folder and not self.keep
        if remove:
            shutil.rmtree(self.folder, ignore_errors=True)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    def logs(self, lines=40):
        """The tails of the daemons' logs, for error messages."""
        out = []
        for name in ("munged", "slurmctld", "slurmd"):
            for suffix in (".log", ".out"):
                p = self.path("log", name + suffix)
                if os.path.exists(p):
                    out.append(f"--- {p}:\n{_tail(p, lines)}")
        return "\n".join(out)

    # the pieces ----------------------------------------------------------------------------------
    def _write_munge_key(self):
        key = self.path("munge", "munge.key")
        fd = os.open(key, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "wb") as f:
            f.write(secrets.token_bytes(1024))

    def _write_conf(self):
        ctld_port, slurmd_port = _free_ports(2)
        self.ports = {"slurmctld": ctld_port, "slurmd": slurmd_port}
        host = socket.gethostname().split(".")[0]
        config_overrides = self.cpus > (os.cpu_count() or 1)
        p = self.path
        lines = [
            "# Written by tests/slurm/cluster.py: a single-node test cluster, everything in this folder.",
            f"ClusterName={self.cluster_name}",
            f"SlurmctldHost={host}(127.0.0.1)",
            f"SlurmctldPort={ctld_port}",
            f"SlurmdPort={slurmd_port}",
            "SlurmUser=root",
            "SlurmdUser=root",
            "AuthType=auth/munge",
            "CredType=cred/munge",
            f"AuthInfo=socket={self.munge_socket},cred_expire={max(5, int(self.requeue_delay))}",
            f"StateSaveLocation={p('state')}",
            f"SlurmdSpoolDir={p('spool')}",
            f"SlurmctldPidFile={p('run', 'slurmctld.pid')}",
            f"SlurmdPidFile={p('run', 'slurmd.pid')}",
            f"SlurmctldLogFile={p('log', 'slurmctld.log')}",
            f"SlurmdLogFile={p('log', 'slurmd.log')}",
            "SlurmctldDebug=info",
            "SlurmdDebug=info",
            "ProctrackType=proctrack/linuxproc",
            "TaskPlugin=task/none",
            "SelectType=select/cons_tres",
            "SelectTypeParameters=CR_Core",
            "SchedulerType=sched/backfill",
            "SchedulerParameters=sched_interval=1,bf_interval=1",
            "MpiDefault=none",
            "SwitchType=switch/none",
            "JobAcctGatherType=jobacct_gather/none",
            "AccountingStorageType=accounting_storage/none",
            "JobCompType=jobcomp/none",
            "ReturnToService=2",
            "JobRequeue=1",
            f"MinJobAge={self.min_job_age}",
            "KillWait=5",
            "InactiveLimit=0",
            "SlurmctldTimeout=30",
            "SlurmdTimeout=30",
            "MessageTimeout=10",
            f"PlugStackConfig={p('plugstack.conf')}",
        ]
        if config_overrides:
            lines.append("SlurmdParameters=config_overrides")
        lines += [
            f"NodeName={self.node_name} NodeAddr=127.0.0.1 NodeHostname={host} CPUs={self.cpus} "
            f"RealMemory={_memory_mib()} State=UNKNOWN",
            f"PartitionName={self.partition} Nodes={self.node_name} Default=YES MaxTime=INFINITE State=UP",
        ]
        with open(self.path("plugstack.conf"), "w") as f:
            f.write("# no SPANK plugins\n")
        with open(self.conf, "w") as f:
            f.write("\n".join(lines) + "\n")

    def _start_munged(self):
        m = self.path("munge")
        self._spawn("munged", [_program("munged"), "--foreground", "--force",
                               f"--socket={self.munge_socket}", f"--key-file={m}/munge.key",
                               f"--pid-file={m}/munged.pid", f"--log-file={self.path('log', 'munged.log')}",
                               f"--seed-file={m}/munged.seed", "--num-threads=2"])
        self._wait_for(lambda: os.path.exists(self.munge_socket), 20, "munged's socket " + self.munge_socket)

    def _spawn(self, name, argv):
        out = open(self.path("log", name + ".out"), "ab")
        proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                                env=self.env(), start_new_session=True, cwd=self.folder)
        out.close()
        self._procs[name] = proc
        self.pids[name] = proc.pid

    def _wait_for(self, ready, timeout, what):
        deadline = time.monotonic() + timeout
        while True:
            for name, proc in self._procs.items():
                if proc.poll() is not None:
                    raise ClusterError(f"{name} exited with status {proc.returncode} while waiting for "
                                       f"{what}\n{self.logs()}")
            if ready():
                return
            if time.monotonic() > deadline:
                extra = self._run(["sinfo", "-N", "-l"], check=False).stdout
                raise ClusterError(f"timed out after {timeout} s waiting for {what}\n{extra}\n{self.logs()}")
            time.sleep(0.2)

    def _controller_up(self):
        r = self._run(["scontrol", "ping"], check=False)
        return r.returncode == 0 and "UP" in r.stdout

    def _node_idle(self):
        r = self._run(["sinfo", "-h", "-N", "-n", self.node_name, "-o", "%T"], check=False)
        return r.returncode == 0 and r.stdout.strip() == "idle"

    def _run(self, argv, check=True, timeout=30):
        try:
            r = subprocess.run(argv, env=self.env(), capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired as e:
            r = subprocess.CompletedProcess(argv, 124, e.stdout or "", e.stderr or "")
        if check and r.returncode != 0:
            raise ClusterError(f"{' '.join(argv)} failed ({r.returncode}): {r.stderr.strip()}")
        return r

    def _terminate(self, pid):
        proc = next((p for p in self._procs.values() if p.pid == pid), None)
        try:
            os.kill(pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
        deadline = time.monotonic() + 10
        while _alive(pid) and time.monotonic() < deadline:
            if proc is not None and proc.poll() is not None:
                break
            time.sleep(0.1)
        if _alive(pid):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        if proc is not None:
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                pass

    def _kill_leftover_steps(self):
        """slurmstepd and job processes that outlived slurmd: those whose environment names this
        cluster's slurm.conf (jobs inherit SLURM_CONF from their submitter) or whose command line
        names this folder. Found by process id in /proc, never by program name."""
        marker = self.folder.encode()
        mine = []
        for entry in os.listdir("/proc"):
            if not entry.isdigit() or int(entry) == os.getpid():
                continue
            pid = int(entry)
            try:
                with open(f"/proc/{pid}/cmdline", "rb") as f:
                    cmd = f.read()
                with open(f"/proc/{pid}/environ", "rb") as f:
                    environ = f.read()
            except OSError:
                continue
            if (b"slurmstepd" in cmd and marker in cmd) or (b"SLURM_CONF=" + self.conf.encode()) in environ \
                    and b"SLURM_JOB_ID=" in environ:
                mine.append(pid)
        for pid in mine:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass

    def _save_state(self):
        with open(self.path("cluster.json"), "w") as f:
            json.dump({"pids": self.pids, "conf": self.conf, "cluster": self.cluster_name,
                       "node": self.node_name, "ports": self.ports, "started_in_s": self.started_in}, f)

    @classmethod
    def attach(cls, folder):
        """The cluster that `cluster.py start FOLDER` started (to stop it from another process)."""
        c = cls(folder)
        with open(c.path("cluster.json")) as f:
            state = json.load(f)
        c.pids = {k: int(v) for k, v in state["pids"].items()}
        c.cluster_name, c.node_name = state["cluster"], state["node"]
        return c


def main(argv):
    usage = "usage: cluster.py start FOLDER [--cpus N] | env FOLDER | stop FOLDER"
    if len(argv) < 2 or argv[0] not in ("start", "stop", "env"):
        print(usage, file=sys.stderr)
        return 2
    cmd, folder = argv[0], os.path.abspath(argv[1])
    if cmd == "start":
        cpus = None
        if len(argv) == 4 and argv[2] == "--cpus":
            cpus = int(argv[3])
        os.makedirs(folder, exist_ok=True)
        try:
            c = SlurmCluster(folder, cpus=cpus).start()
        except ClusterError as e:
            print(f"cluster.py: error: {e}", file=sys.stderr)
            return 1
        print(f"# cluster {c.cluster_name} up in {c.started_in:.1f} s (pids {c.pids})", file=sys.stderr)
        print(f"export SLURM_CONF={c.conf}")
        return 0
    if cmd == "env":
        print(f"export SLURM_CONF={os.path.join(folder, 'slurm.conf')}")
        return 0
    try:
        c = SlurmCluster.attach(folder)
    except OSError as e:
        print(f"cluster.py: error: no cluster in {folder}: {e}", file=sys.stderr)
        return 1
    c.stop(remove=False)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
