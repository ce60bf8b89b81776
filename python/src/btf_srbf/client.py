"""A client for btf-server's HTTP API (proto/openapi.yaml), the Python twin of ``btf-client``'s job
commands: the same server and token lookup, the same checks.

Which server and token, each from the first of (client/jobs/client_config.h):
  1. the arguments: ``server="http://host:8080"``, ``token_file="path"``
  2. the environment: ``$BTF_SERVER`` (a URL), ``$BTF_TOKEN`` (the token itself)
  3. the config file ``$XDG_CONFIG_HOME/btf/client.json`` (else ``~/.config/btf/client.json``):
     ``{"server": "http://host:8080", "token_file": "~/btf-token"}`` (a relative token_file is
     relative to the config file's folder)
  4. http://127.0.0.1:8080 and no token.

Only the standard library: urllib for HTTP, zipfile to pack a dataset folder, hashlib for SHA-256.
"""
from __future__ import annotations

import base64
import hashlib
import json
import os
import pathlib
import tempfile
import time
import urllib.error
import urllib.parse
import urllib.request
import zipfile
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Optional

DEFAULT_SERVER = "http://127.0.0.1:8080"
FINAL_STATES = ("succeeded", "failed", "cancelled")


class ClientError(RuntimeError):
    """The server refused a request (its own message), or could not be reached."""

    def __init__(self, message: str, status: int | None = None, code: str | None = None):
        super().__init__(message)
        self.status = status
        self.code = code


class JobFailed(ClientError):
    """The job ended failed or cancelled; ``job`` is its last state."""

    def __init__(self, message: str, job: dict[str, Any]):
        super().__init__(message)
        self.job = job


@dataclass
class ServerSettings:
    url: str
    url_source: str
    token: Optional[str]
    token_source: str


def _server_url(text: str) -> Optional[str]:
    """A server URL as btf-client takes it: http://HOST[:PORT], or HOST:PORT (http assumed)."""
    if "://" not in text:
        text = "http://" + text
    parsed = urllib.parse.urlsplit(text)
    if parsed.scheme != "http" or not parsed.hostname or parsed.path not in ("", "/") or parsed.query:
        return None
    try:
        parsed.port
    except ValueError:
        return None
    return f"http://{parsed.netloc}"


def config_file_path() -> pathlib.Path:
    if os.environ.get("XDG_CONFIG_HOME"):
        return pathlib.Path(os.environ["XDG_CONFIG_HOME"]) / "btf" / "client.json"
    if os.environ.get("HOME"):
        return pathlib.Path(os.environ["HOME"]) / ".config" / "btf" / "client.json"
    return pathlib.Path(".config") / "btf" / "client.json"


def _read_token(path: pathlib.Path, source: str) -> str:
    try:
        token = path.expanduser().read_text().strip()
    except OSError as e:
        raise ClientError(f"cannot read the token file {path} ({source}): {e.strerror}") from None
    if not token:
        raise ClientError(f"the token file {path} ({source}) is empty")
    return token


def resolve_server_settings(server: Optional[str] = None, token_file: Optional[str] = None) -> ServerSettings:
    """The server and token to use, and where each came from (for messages)."""
    config: dict[str, Any] = {}
    config_path = config_file_path()
    if config_path.exists():
        try:
            config = json.loads(config_path.read_text())
        except ValueError as e:
            raise ClientError(f"{config_path}: not valid JSON ({e})") from None
        if not isinstance(config, dict):
            raise ClientError(f'{config_path}: must be a JSON object such as {{"server": "{DEFAULT_SERVER}"}}')
    if server is not None:
        url, url_source = _server_url(server), "server="
        if url is None:
            raise ClientError(f'server must be a URL like {DEFAULT_SERVER}, got "{server}"')
    elif os.environ.get("BTF_SERVER"):
        url, url_source = _server_url(os.environ["BTF_SERVER"]), "$BTF_SERVER"
        if url is None:
            raise ClientError(f'$BTF_SERVER must be a URL like {DEFAULT_SERVER}, got "{os.environ["BTF_SERVER"]}"')
    elif isinstance(config.get("server"), str):
        url, url_source = _server_url(config["server"]), str(config_path)
        if url is None:
            raise ClientError(f'{config_path}: "server" must be a URL like {DEFAULT_SERVER}')
    else:
        url, url_source = DEFAULT_SERVER, "the default"
    token: Optional[str] = None
    token_source = ""
    if token_file is not None:
        token, token_source = _read_token(pathlib.Path(token_file), "token_file="), f"token_file={token_file}"
    elif os.environ.get("BTF_TOKEN"):
        token, token_source = os.environ["BTF_TOKEN"].strip(), "$BTF_TOKEN"
    elif isinstance(config.get("token_file"), str):
        path = pathlib.Path(config["token_file"]).expanduser()
        if not path.is_absolute():
            path = config_path.parent / path
        token, token_source = _read_token(path, str(config_path)), f"token_file {path} in {config_path}"
    return ServerSettings(url, url_source, token, token_source)


def _job_path(job_id: str) -> str:
    """The job's path under the API; the id quoted, so that no id names another path."""
    return f"/v1/jobs/{urllib.parse.quote(job_id, safe='')}"


def _pack_folder(folder: pathlib.Path, archive: pathlib.Path) -> None:
    """Every regular file under `folder`, sorted, with fixed times: the same bytes for the same files,
    so that a folder sent twice is one dataset on the server (as btf-client packs it)."""
    files = sorted(p for p in folder.rglob("*") if p.is_file())
    if not files:
        raise ClientError(f"{folder} holds no files")
    with zipfile.ZipFile(archive, "w") as z:
        for p in files:
            info = zipfile.ZipInfo(p.relative_to(folder).as_posix(), date_time=(1980, 1, 1, 0, 0, 0))
            stored = p.suffix.lower() in (".jpg", ".jpeg", ".png")
            info.compress_type = zipfile.ZIP_STORED if stored else zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, p.read_bytes())


class Client:
    """One btf-server. Every method raises ClientError with the server's own message when it refuses."""

    def __init__(self, server: Optional[str] = None, token_file: Optional[str] = None, timeout: float = 60):
        self.settings = resolve_server_settings(server, token_file)
        self.timeout = timeout

    # -- HTTP ---------------------------------------------------------------------------------------

    def _request(self, method: str, path: str, body: Any = None, headers: dict[str, str] | None = None,
                 timeout: float | None = None):
        request = urllib.request.Request(self.settings.url + path, data=body, method=method)
        if self.settings.token:
            request.add_header("Authorization", f"Bearer {self.settings.token}")
        for k, v in (headers or {}).items():
            request.add_header(k, v)
        try:
            return urllib.request.urlopen(request, timeout=timeout or self.timeout)
        except urllib.error.HTTPError as e:
            raise self._refusal(e) from None
        except (urllib.error.URLError, OSError) as e:
            reason = getattr(e, "reason", e)
            raise ClientError(f"cannot connect to the server at {self.settings.url} ({reason})") from None

    def _refusal(self, e: urllib.error.HTTPError) -> ClientError:
        text = e.read().decode("utf-8", "replace")
        try:
            error = json.loads(text)["error"]
            message, code = error["message"], error.get("code")
        except (ValueError, KeyError, TypeError):
            message, code = f"the server at {self.settings.url} answered HTTP {e.code}: {text[:200]} (is it btf-server?)", None
        if e.code == 401:
            message += f" (the token came from {self.settings.token_source})" if self.settings.token else \
                " (no token was given: token_file=, $BTF_TOKEN or \"token_file\" in the config file)"
        return ClientError(message, e.code, code)

    def _json(self, method: str, path: str, document: Any = None) -> Any:
        body = None if document is None else json.dumps(document).encode()
        headers = {"Content-Type": "application/json"} if body is not None else {}
        with self._request(method, path, body, headers) as response:
            data = response.read()
        return json.loads(data) if data else None

    # -- datasets and jobs --------------------------------------------------------------------------

    def upload(self, dataset: str | os.PathLike[str], name: Optional[str] = None) -> dict[str, Any]:
        """Uploads a dataset (a .zip as it is, or a folder packed into one) unless the server has the same
        bytes already; returns the dataset's record. `name`: what lists show (default: the file's or folder's)."""
        path = pathlib.Path(dataset).resolve()
        if not path.exists():
            raise ClientError(f"{dataset}: no such file or folder")
        with tempfile.TemporaryDirectory(prefix="btf-srbf-") as tmp:
            archive = path
            if path.is_dir():
                archive = pathlib.Path(tmp) / "dataset.zip"
                _pack_folder(path, archive)
            # Datasets are gigabytes: hashed and sent from the file, never held in memory whole.
            digest = hashlib.sha256()
            with open(archive, "rb") as f:
                for chunk in iter(lambda: f.read(1 << 20), b""):
                    digest.update(chunk)
            try:
                return self._json("GET", f"/v1/datasets/{digest.hexdigest()}")
            except ClientError as e:
                if e.status != 404:
                    raise
            query = "?name=" + urllib.parse.quote(name or path.name, safe="")
            headers = {"Content-Type": "application/zip", "Content-Length": str(archive.stat().st_size),
                       "Content-Digest": "sha-256=:" + base64.b64encode(digest.digest()).decode() + ":"}
            with open(archive, "rb") as body, \
                    self._request("POST", "/v1/datasets" + query, body, headers, timeout=max(self.timeout, 600)) as response:
                return json.loads(response.read())

    def submit(self, dataset: str | os.PathLike[str], name: Optional[str] = None, **options: Any) -> str:
        """Uploads the dataset (see upload) and creates a fit job with btf-fit's options under their JSON
        keys (``lobes=8, iterations=40, c_mip=1e-5, reparam="halfway"``: proto/openapi.yaml's FitOptions);
        returns the job's id."""
        record = self.upload(dataset, name)
        job = self._json("POST", "/v1/jobs", {"dataset": record["id"], "options": options})
        return job["id"]

    def job(self, job_id: str) -> dict[str, Any]:
        return self._json("GET", _job_path(job_id))

    def _pages(self, path: str, key: str) -> list[dict[str, Any]]:
        items: list[dict[str, Any]] = []
        token = ""
        while True:
            page = self._json("GET", f"{path}?page_size=1000" + (f"&page_token={urllib.parse.quote(token, safe='')}" if token else ""))
            items += page.get(key, [])
            token = page.get("next_page_token", "")
            if not token:
                return items

    def jobs(self) -> list[dict[str, Any]]:
        """Every job, oldest first (every page)."""
        return self._pages("/v1/jobs", "jobs")

    def datasets(self) -> list[dict[str, Any]]:
        return self._pages("/v1/datasets", "datasets")

    def cancel(self, job_id: str) -> dict[str, Any]:
        """Asks the job to stop: a queued one at once, a running one at the fit's next round."""
        return self._json("POST", f"{_job_path(job_id)}:cancel")

    def delete(self, job_id: str) -> None:
        self._json("DELETE", _job_path(job_id))

    def _events(self, job_id: str) -> Iterator[dict[str, Any]]:
        """The job's states from its event stream, until the stream ends."""
        with self._request("GET", f"{_job_path(job_id)}/events", headers={"Accept": "text/event-stream"},
                           timeout=max(self.timeout, 120)) as response:
            data: list[str] = []
            for raw in response:
                line = raw.decode("utf-8").rstrip("\r\n")
                if not line:
                    if data:
                        yield json.loads("\n".join(data))
                    data = []
                elif line.startswith("data:"):
                    data.append(line[5:].lstrip(" "))

    def watch(self, job_id: str, on_progress: Optional[Callable[[dict[str, Any]], None]] = None, poll: bool = False,
              interval: float = 0.5) -> dict[str, Any]:
        """Follows the job until it ends (the event stream; polling where the stream is refused or
        `poll`), calling on_progress with each state; returns the final state, raises JobFailed when
        the job failed or was cancelled."""
        job: Optional[dict[str, Any]] = None
        if not poll:
            try:
                for job in self._events(job_id):
                    if on_progress:
                        on_progress(job)
                    if job.get("state") in FINAL_STATES:
                        break
            except ClientError as e:
                if e.status not in (503, None):
                    raise
            except OSError:
                pass  # the stream broke: poll for the rest
        while job is None or job.get("state") not in FINAL_STATES:
            job = self.job(job_id)
            if on_progress:
                on_progress(job)
            if job.get("state") not in FINAL_STATES:
                time.sleep(interval)
        if job["state"] != "succeeded":
            reason = job.get("error", {}).get("message", "") if isinstance(job.get("error"), dict) else ""
            raise JobFailed(f"job {job_id} {'was cancelled' if job['state'] == 'cancelled' else 'failed'}" +
                            (f": {reason}" if reason else ""), job)
        return job

    def download(self, job_id: str, path: str | os.PathLike[str]) -> pathlib.Path:
        """Downloads a succeeded job's model into `path` (written beside it, then renamed) once its
        SHA-256 is the one in the job's result; raises ClientError otherwise, leaving `path` as it was."""
        job = self.job(job_id)
        expected = (job.get("result") or {}).get("model", {}).get("sha256")
        target = pathlib.Path(path)
        part = target.with_name(target.name + ".part")
        digest = hashlib.sha256()
        with self._request("GET", f"{_job_path(job_id)}/model", timeout=max(self.timeout, 600)) as response:
            try:  # streamed into the part, hashed on the way: a model is not held in memory whole
                with open(part, "wb") as f:
                    for chunk in iter(lambda: response.read(1 << 20), b""):
                        digest.update(chunk)
                        f.write(chunk)
                    f.flush()
                    os.fsync(f.fileno())
                if expected is None:
                    expected = self.job(job_id).get("result", {}).get("model", {}).get("sha256")
                got = digest.hexdigest()
                if got != expected:
                    raise ClientError(f"the downloaded model's SHA-256 is {got}, not the server's {expected}; {target} is left as it was")
            except BaseException:
                part.unlink(missing_ok=True)
                raise
        os.replace(part, target)
        return target
