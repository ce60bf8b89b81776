// The dashboard's access to the server's API (proto/openapi.yaml), authenticated by the session
// cookie. State-changing requests carry the session's CSRF token (GET /session); a 401 means the
// session ended: back to the sign-in page.

let csrf = null;
let expiresAt = null;

export class ApiError extends Error {
  constructor(status, code, message) {
    super(message);
    this.status = status;
    this.code = code;
  }
}

export async function startSession() {
  const response = await fetch("/session", { credentials: "same-origin" });
  if (response.status === 401) signedOut();
  const session = await response.json();
  csrf = session.csrf;
  expiresAt = session.expires_at;
  return session;
}

export function sessionExpiry() {
  return expiresAt;
}

function signedOut() {
  window.location.replace("/sign-in");
  throw new ApiError(401, "unauthorized", "signed out");
}

async function errorOf(response) {
  try {
    const body = await response.json();
    return new ApiError(response.status, body.error.code, body.error.message);
  } catch (e) {
    return new ApiError(response.status, "http", `HTTP ${response.status}`);
  }
}

// A JSON request: the parsed answer, or ApiError with the server's own message.
export async function api(method, path, body) {
  const headers = {};
  if (method !== "GET") headers["X-CSRF-Token"] = csrf;
  if (body !== undefined) headers["Content-Type"] = "application/json";
  const response = await fetch(path, {
    method,
    headers,
    credentials: "same-origin",
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  if (response.status === 401) signedOut();
  if (!response.ok) throw await errorOf(response);
  if (response.status === 204) return null;
  return response.json();
}

// A binary GET (the model file): an ArrayBuffer.
export async function fetchBytes(path, onProgress) {
  const response = await fetch(path, { credentials: "same-origin" });
  if (response.status === 401) signedOut();
  if (!response.ok) throw await errorOf(response);
  const total = Number(response.headers.get("Content-Length")) || 0;
  if (!onProgress || !response.body || !total) return response.arrayBuffer();
  const bytes = new Uint8Array(total);
  const reader = response.body.getReader();
  let at = 0;
  for (;;) {
    const { done, value } = await reader.read();
    if (done) break;
    bytes.set(value, at);
    at += value.length;
    onProgress(at, total);
  }
  return bytes.buffer;
}

// A binary POST (a file sent as it is, the answer binary): an ArrayBuffer, or ApiError with the server's
// own message.
export async function postBytes(path, file) {
  const response = await fetch(path, {
    method: "POST",
    headers: { "X-CSRF-Token": csrf, "Content-Type": "application/octet-stream" },
    credentials: "same-origin",
    body: file,
  });
  if (response.status === 401) signedOut();
  if (!response.ok) throw await errorOf(response);
  return response.arrayBuffer();
}

// Uploads a dataset (.zip, or a UBO2014 .btf file) as the body of POST /v1/datasets, streamed by the browser from the file
// (never read into the page's memory), with its progress. Resolves to the dataset's summary.
export function uploadDataset(file, onProgress) {
  return new Promise((resolve, reject) => {
    const name = file.name.replace(/\.(zip|btf)$/i, "");
    const request = new XMLHttpRequest();
    request.open("POST", `/v1/datasets?name=${encodeURIComponent(name)}`);
    request.setRequestHeader("Content-Type", /\.btf$/i.test(file.name) ? "application/octet-stream" : "application/zip");
    request.setRequestHeader("X-CSRF-Token", csrf);
    request.upload.onprogress = (event) => {
      if (event.lengthComputable) onProgress(event.loaded, event.total);
    };
    request.onerror = () => reject(new ApiError(0, "network", "the upload was interrupted (network error)"));
    request.onload = () => {
      let body = null;
      try {
        body = JSON.parse(request.responseText);
      } catch (e) {
        /* no JSON */
      }
      if (request.status === 401) signedOut();
      if (request.status === 200 || request.status === 201) resolve(body);
      else reject(new ApiError(request.status, body?.error?.code ?? "http", body?.error?.message ?? `HTTP ${request.status}`));
    };
    request.send(file);
  });
}

export async function signOut() {
  await fetch("/sign-out", { method: "POST", headers: { "X-CSRF-Token": csrf ?? "" }, credentials: "same-origin" });
  window.location.replace("/sign-in");
}
