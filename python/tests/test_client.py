"""The client against a real btf-server on loopback: submit, watch (stream and polling), download
with the SHA-256 check, list, cancel, delete, and the server's own refusals."""
import os
import pathlib
import re
import socket
import subprocess
import time

import numpy as np
import pytest

from btf_srbf import Client, ClientError, JobFailed, read_model
from conftest import program


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def server(tmp_path):
    port = free_port()
    process = subprocess.Popen([str(program("BTF_SERVER_BINARY")), "--data-dir", str(tmp_path / "data"), "--listen", f"127.0.0.1:{port}"],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    url = f"http://127.0.0.1:{port}"
    token_file = tmp_path / "data" / "token"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=1):
                if token_file.exists():
                    break
        except OSError:
            time.sleep(0.1)
    yield url, token_file
    process.terminate()
    process.wait(timeout=60)


def test_a_fit_on_the_server_from_python_end_to_end(server, synthetic_dataset, tmp_path):
    url, token_file = server
    client = Client(server=url, token_file=str(token_file))
    job_id = client.submit(synthetic_dataset, lobes=3, modes=2, iterations=3, coarsest_iterations=40, subsample_iterations=0)
    assert re.fullmatch(r"[0-9a-zA-Z_-]+", job_id)
    states = []
    final = client.watch(job_id, on_progress=states.append)
    assert final["state"] == "succeeded" and states[-1]["state"] == "succeeded"
    assert client.watch(job_id, poll=True)["state"] == "succeeded"  # polling gives the same end
    model_file = client.download(job_id, tmp_path / "model.btfm")
    model = read_model(model_file)
    assert (model.lobes, model.modes) == (3, 2) and model.source.get("name") == "weave"
    values = model.evaluate(0, np.arange(8), np.arange(8), [0, 0, 1], [0.3, 0, 0.954])
    assert values.shape == (8, 3) and np.all(np.isfinite(values))
    assert job_id in [j["id"] for j in client.jobs()]
    assert any(d.get("name") == "weave" for d in client.datasets())
    # The same folder again is the same dataset; a job cancelled while queued or running ends cancelled.
    second = client.submit(synthetic_dataset, lobes=3, iterations=400, coarsest_iterations=3000)
    client.cancel(second)
    with pytest.raises(JobFailed, match="was cancelled"):
        client.watch(second)
    client.delete(second)
    with pytest.raises(ClientError, match="no job"):
        client.job(second)


def test_refusals_carry_the_servers_words(server, synthetic_dataset, tmp_path, monkeypatch):
    url, token_file = server
    with pytest.raises(ClientError, match="finest_level"):
        Client(server=url, token_file=str(token_file)).submit(synthetic_dataset, finest_level=9)
    with pytest.raises(ClientError) as refused:
        Client(server=url).jobs()  # no token
    assert refused.value.status == 401 and "no token was given" in str(refused.value)
    with pytest.raises(ClientError, match="cannot connect"):
        Client(server=f"http://127.0.0.1:{free_port()}").jobs()
    with pytest.raises(ClientError, match="must be a URL"):
        Client(server="ftp://somewhere")
    # The environment and the config file, as btf-client reads them.
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    (tmp_path / "config" / "btf").mkdir(parents=True)
    (tmp_path / "config" / "btf" / "client.json").write_text(f'{{"server": "{url}", "token_file": "{token_file}"}}')
    monkeypatch.delenv("BTF_SERVER", raising=False)
    monkeypatch.delenv("BTF_TOKEN", raising=False)
    client = Client()
    assert client.settings.url == url and client.settings.token_source.startswith("token_file")
    assert isinstance(client.jobs(), list)
    monkeypatch.setenv("BTF_TOKEN", "wrong")
    with pytest.raises(ClientError) as wrong:
        Client().jobs()
    assert wrong.value.status == 401 and "$BTF_TOKEN" in str(wrong.value)
