// The HTTP API of btf-server (proto/openapi.yaml is its contract, served at GET /v1/openapi.yaml):
//
//   GET  /health                  200 with the device once it is open, 503 before (no token needed)
//   GET  /v1/openapi.yaml         the OpenAPI document
//   POST /v1/datasets             a dataset's .zip as the body: 201 with its summary (200 when the same
//                                 bytes were sent before), 422 with the reader's error
//   GET  /v1/datasets             every dataset
//   GET  /v1/datasets/{id}        one dataset
//   DELETE /v1/datasets/{id}      204: its file and the level stores only its jobs used are removed; 409
//                                 while a queued or running job uses it
//   POST /v1/jobs                 {"dataset": id, "options": {...}}: 201 with the job, queued; with an
//                                 Idempotency-Key seen before: 200 with the job that key made
//                                 (Idempotent-Replayed: true), 422 when it came with another request
//   GET  /v1/jobs                 every job
//   GET  /v1/jobs/{id}            one job: state, done, progress, error, result
//   GET  /v1/jobs/{id}/events     Server-Sent Events: the job each time it changes, heartbeats, the end
//                                 after the event in which it is done; Last-Event-ID resumes; 503 beyond
//                                 max_event_streams streams at once
//   POST /v1/jobs/{id}:cancel     202 (running: the fit stops at its next round), 200 when it already ended cancelled
//   GET  /v1/jobs/{id}/model      the model file (ETag = its SHA-256, Range served); 409 while the job has none
//   GET  /v1/jobs/{id}/report     the fit report; its files (images) at /v1/jobs/{id}/report/{name}
//   GET  /v1/jobs/{id}/shader     the model's GLSL ES 3.00 (WebGL2) shader and its texture layers, for
//                                 the dashboard's preview (?filter=texels|parameters, default the fit's choice)
//   GET  /v1/fit-options          the fit option table: every option's key, kind, range, default and help
//
// Every route but /health needs "Authorization: Bearer <token>", or a dashboard session's cookie
// (web.h: then POST and DELETE need its X-CSRF-Token too); both are checked before the body is read.
// Every failure is {"error": {"code", "message", "details"}} with a 4xx or 5xx status.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>

#include "http.h"
#include "job_events.h"
#include "paths.h"
#include "sessions.h"
#include "state.h"
#include "worker.h"

namespace btf::server {

struct ApiOptions {
    std::string token;
    uint64_t max_upload_bytes = uint64_t{4} << 30;  // the largest dataset upload
    std::size_t max_json_bytes = std::size_t{1} << 20;  // the largest JSON request body
    // Event streams open at once: each holds an HTTP thread, so fewer than the threads, leaving the
    // rest to polling and uploads.
    std::size_t max_event_streams = 32;
    std::chrono::milliseconds event_heartbeat{10000};     // a comment line on a stream that has been quiet this long
};

// Registers the gate (token or session, refused encodings, size caps) and every route on `http`,
// the dashboard's (web.h) included. The objects must outlive it.
void add_api_routes(HttpServer& http, State& state, Worker& worker, JobEvents& events, const ServerPaths& paths,
                    const ApiOptions& options, Sessions& sessions);

}  // namespace btf::server
