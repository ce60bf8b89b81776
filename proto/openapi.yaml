openapi: 3.0.3
info:
  title: btf-server
  version: 0.1.0
  description: |
    The BTF fitting service: upload a dataset, submit a fit, watch its progress, download the model.
    Fits run on the server's Vulkan device (one at a time unless the server runs with --jobs N) with
    the same library as btf-fit, and give the same model, bit for bit, for the same dataset, options
    and device.

    Every route but /health needs `Authorization: Bearer <token>` (the server's token file), or the
    cookie of a dashboard session (server/web.h: a browser signs in at /sign-in with the token; then
    POST and DELETE need the session's `X-CSRF-Token` and must not come from another site, else 403);
    a request without either, or with a wrong one, is refused with 401 before its body is read. Every failure is a
    JSON `Error` with a 4xx or 5xx status; a method a path does not serve is a 405 with Allow. Request bodies need Content-Length or chunked
    Transfer-Encoding; Content-Encoding and multipart bodies are refused (415).

    Connections (any route): the server serves `--http-threads` at once and lets as many more wait; a
    connection beyond those is answered at once, before its request is read, with 503 `overloaded`
    and `Retry-After: 1`. A request whose line and headers do not arrive within `--header-timeout`
    seconds (default 10) is answered 408 `request_timeout` and its connection closed. Both use the
    `Error` shape and close the connection.

    Jobs follow the long-running-operation shape: `state`, `done`, `progress`, `error`, `result`;
    poll GET /v1/jobs/{id}, or follow GET /v1/jobs/{id}/events (Server-Sent Events).
servers:
  - url: http://127.0.0.1:8080
security:
  - bearer: []
paths:
  /health:
    get:
      summary: Whether the server is ready (its Vulkan device is open)
      security: []
      responses:
        "200":
          description: Ready
          content:
            application/json:
              schema:
                type: object
                required: [status, device, version]
                properties:
                  status: {type: string, enum: [ok]}
                  device: {type: string, description: "The Vulkan device, in one line"}
                  version: {type: string, description: "The server's software: \"btf <version> (commit <git describe>)\""}
        "503":
          $ref: "#/components/responses/Error"
  /v1/openapi.yaml:
    get:
      summary: This document
      responses:
        "200":
          description: The OpenAPI document
          content:
            application/yaml:
              schema: {type: object, description: "This document"}
        "401": {$ref: "#/components/responses/Error"}
  /v1/datasets:
    post:
      summary: Upload a dataset
      description: |
        The body is a .zip of a Bonn UBO2003 folder or of a manifest (proto/manifest.md), or a Bonn
        UBO2014 .btf file (known by its signature, !DFMF or !FMF), streamed to disk and hashed on the
        way; its id is the SHA-256 of the bytes. Nothing is extracted: the reader opens the file as it
        is, and one it cannot read is refused with its error (422) and not kept. The same bytes sent again are stored once (200 with the dataset recorded first,
        under the name it was given first).
      parameters:
        - name: name
          in: query
          required: false
          description: "What lists, models and plots call the dataset (btf-client sends the folder's or the archive's name); without it, the archive's own name. 1 to 200 bytes, no control characters (400 bad_name)"
          schema: {type: string, minLength: 1, maxLength: 200, pattern: "^[^\\x00-\\x1f\\x7f]+$"}
        - name: Content-Digest
          in: header
          required: false
          description: "RFC 9530, `sha-256=:<base64>:` (other algorithms beside it are ignored); checked against the body (400 when it differs)"
          schema: {type: string, pattern: "^sha-256=:[A-Za-z0-9+/]{43}=:$"}
      requestBody:
        required: true
        content:
          application/zip:
            schema: {type: string, format: binary}
          application/octet-stream:
            schema: {type: string, format: binary}
      responses:
        "201":
          description: Stored and read
          headers:
            Location: {schema: {type: string}}
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Dataset"}
        "200":
          description: The same bytes were uploaded before
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Dataset"}
        "400": {$ref: "#/components/responses/Error"}
        "401": {$ref: "#/components/responses/Error"}
        "413": {$ref: "#/components/responses/Error"}
        "415": {$ref: "#/components/responses/Error"}
        "422": {$ref: "#/components/responses/Error"}
        "507": {$ref: "#/components/responses/Error"}
    get:
      summary: The datasets, a page at a time
      parameters:
        - $ref: "#/components/parameters/PageSize"
        - $ref: "#/components/parameters/DatasetPageToken"
      responses:
        "200":
          description: The datasets, oldest first
          content:
            application/json:
              schema:
                type: object
                required: [datasets]
                properties:
                  datasets:
                    type: array
                    items: {$ref: "#/components/schemas/Dataset"}
                  next_page_token: {$ref: "#/components/schemas/NextPageToken"}
        "400": {$ref: "#/components/responses/Error"}
        "401": {$ref: "#/components/responses/Error"}
  /v1/datasets/{id}:
    get:
      summary: One dataset
      parameters:
        - {name: id, in: path, required: true, schema: {type: string}}
      responses:
        "200":
          description: The dataset
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Dataset"}
        "401": {$ref: "#/components/responses/Error"}
        "404": {$ref: "#/components/responses/Error"}
    delete:
      summary: Delete a dataset
      description: |
        Removes the uploaded file and the level stores that only its jobs used. Refused (409) while a
        queued or running job uses it. Its finished jobs stay, models and reports included. The same
        bytes may be uploaded again.
      parameters:
        - {name: id, in: path, required: true, schema: {type: string}}
      responses:
        "204":
          description: Deleted
        "401": {$ref: "#/components/responses/Error"}
        "404": {$ref: "#/components/responses/Error"}
        "409": {$ref: "#/components/responses/Error"}
  /v1/jobs:
    post:
      summary: Submit a fit
      description: |
        With an Idempotency-Key, a retry is safe: the same key with the same request (the same dataset
        and options, however spelt) within 24 hours answers the job it made (200,
        `Idempotent-Replayed: true`) instead of making another; with a different request, 422.
      parameters:
        - name: Idempotency-Key
          in: header
          required: false
          description: "1 to 255 visible ASCII characters, e.g. a UUID"
          schema: {type: string, minLength: 1, maxLength: 255, pattern: "^[!-~]+$"}
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: object
              additionalProperties: false
              required: [dataset]
              properties:
                dataset: {type: string, description: "A dataset's id"}
                options: {$ref: "#/components/schemas/FitOptions"}
      responses:
        "201":
          description: Queued
          headers:
            Location: {schema: {type: string}}
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Job"}
        "200":
          description: The job this Idempotency-Key made before
          headers:
            Location: {schema: {type: string}}
            Idempotent-Replayed: {schema: {type: string, enum: ["true"]}}
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Job"}
        "400": {$ref: "#/components/responses/Error"}
        "401": {$ref: "#/components/responses/Error"}
        "404": {$ref: "#/components/responses/Error"}
        "413": {$ref: "#/components/responses/Error"}
        "422": {$ref: "#/components/responses/Error"}
    get:
      summary: The jobs, a page at a time
      description: |
        Deleted jobs (DELETE /v1/jobs/{id}, or the server's --keep-finished retention) are not listed.
      parameters:
        - $ref: "#/components/parameters/PageSize"
        - $ref: "#/components/parameters/JobPageToken"
      responses:
        "200":
          description: The jobs in submission order
          content:
            application/json:
              schema:
                type: object
                required: [jobs]
                properties:
                  jobs:
                    type: array
                    items: {$ref: "#/components/schemas/Job"}
                  next_page_token: {$ref: "#/components/schemas/NextPageToken"}
        "400": {$ref: "#/components/responses/Error"}
        "401": {$ref: "#/components/responses/Error"}
  /v1/jobs/{id}:
    get:
      summary: One job, with its progress or its result
      parameters:
        - {name: id, in: path, required: true, schema: {type: string}}
      responses:
        "200":
          description: The job
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Job"}
        "401": {$ref: "#/components/responses/Error"}
        "404": {$ref: "#/components/responses/Error"}
    delete:
      summary: Delete a job, its model and its report
      description: |
        The job is gone at once: it is no longer listed or found (404), its idempotency key is
        forgotten, and its folder (checkpoint, model, report) is removed. A queued job never starts; a
        running one is cancelled first and its folder removed as soon as its fit has stopped. Its
        dataset stays.
      parameters:
        - {name: id, in: path, required: true, schema: {type: string}}
      responses:
        "204":
          description: Deleted
        "401": {$ref: "#/components/responses/Error"}
        "404": {$ref: "#/components/responses/Error"}
  /v1/jobs/{id}/events:
    get:
      summary: The job's progress as Server-Sent Events
      description: |
        Each event is `id: <n>`, `event: job` and `data: <the Job, one line of JSON>`, sent when the job
        changes (at most 4 a second: the latest state, not every step); a comment line `: heartbeat`
        when it has been quiet for the server's heartbeat interval (10 s by default). The stream ends
        after the event in which the job is done. Event ids grow, also across restarts of the server;
        with Last-Event-ID the state of that id is not sent again. A server that already serves its
        maximum of streams answers 503 with Retry-After: poll GET /v1/jobs/{id} instead.
      parameters:
        - {name: id, in: path, required: true, schema: {type: string}}
        - name: Last-Event-ID
          in: header
          required: false
          schema: {type: string, pattern: "^[0-9]{0,19}$", description: "An event id this server sent (they fit in 63 bits); empty: none"}
      responses:
        "200":
          description: The event stream
          content:
            text/event-stream:
              schema:
                type: object
                description: One event
                required: [data]
                properties:
                  id: {type: string, pattern: "^[0-9]+$"}
                  event: {type: string, enum: [job]}
                  data: {type: string, description: "The Job, one line of JSON"}
        "400": {$ref: "#/components/responses/Error"}
        "401": {$ref: "#/components/responses/Error"}
        "404": {$ref: "#/components/responses/Error"}
        "503": {$ref: "#/components/responses/Error"}
  /v1/jobs/{id}:cancel:
    post:
      summary: Cancel a job (best effort)
      description: |
        A queued job ends cancelled at once (200). A running one is asked to stop (202): the fit stops
        at its next round and the job ends cancelled, its checkpoint kept. A job already cancelled
        answers 200; one that succeeded or failed, 409.
      parameters:
        - {name: id, in: path, required: true, schema: {type: string}}
      responses:
        "200":
          description: Cancelled
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Job"}
        "202":
          description: Asked to stop
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Job"}
        "401": {$ref: "#/components/responses/Error"}
        "404": {$ref: "#/components/responses/Error"}
        "409": {$ref: "#/components/responses/Error"}
  /v1/jobs/{id}/model:
    get:
      summary: The model file of a succeeded job (proto/model-format.md)
      description: "Byte ranges are served (`Range: bytes=N-`), so that an interrupted download resumes."
      parameters:
        - {name: id, in: path, required: true, schema: {type: string}}
        - name: If-None-Match
          in: header
          required: false
          description: 'The ETag of the copy the client holds, a comma-separated list of them (weak W/"..." compared weakly), or "*": 304 when one matches'
          schema: {type: string}
        - name: Range
          in: header
          required: false
          schema: {type: string}
      responses:
        "200":
          description: The model
          headers:
            ETag: {description: "The quoted SHA-256 of the file", schema: {type: string}}
            Content-Length: {schema: {type: integer}}
          content:
            application/octet-stream:
              schema: {type: string, format: binary}
        "206":
          description: The range asked for
          headers:
            Content-Range: {schema: {type: string}}
          content:
            application/octet-stream:
              schema: {type: string, format: binary}
        "304":
          description: The model is the one named by If-None-Match
        "401": {$ref: "#/components/responses/Error"}
        "404": {$ref: "#/components/responses/Error"}
        "409": {$ref: "#/components/responses/Error"}
        "416": {$ref: "#/components/responses/Error"}
  /v1/jobs/{id}/report:
    get:
      summary: The fit report of a succeeded job (what btf-fit writes as MODEL.report.json)
      parameters:
        - {name: id, in: path, required: true, schema: {type: string}}
      responses:
        "200":
          description: "The report: dataset, device, model shape and size, time, per level RMS, held-out RMS, time, iterations, terminations and convergence, the rendered error per level (`rendered_error`: between texels and between levels for the viewer's `parameters` and `texels` filtering and for one progressive frame of `texels` (`texels_one_frame`), compute/report/rendered_error.h), settings, per-direction RMS of the comparison images; `files` names its images, served under `files.base`"
          content:
            application/json:
              schema:
                type: object
                required: [files]
                properties:
                  files:
                    type: object
                    required: [base, names]
                    properties:
                      base: {type: string}
                      names: {type: array, items: {type: string}}
        "401": {$ref: "#/components/responses/Error"}
        "404": {$ref: "#/components/responses/Error"}
        "409": {$ref: "#/components/responses/Error"}
  /v1/jobs/{id}/report/{name}:
    get:
      summary: One file of a succeeded job's report (the convergence plot, the comparison images)
      parameters:
        - {name: id, in: path, required: true, schema: {type: string}}
        - {name: name, in: path, required: true, schema: {type: string}}
      responses:
        "200":
          description: The file
          content:
            image/png:
              schema: {type: string, format: binary}
            image/svg+xml:
              schema: {type: string}
        "401": {$ref: "#/components/responses/Error"}
        "404": {$ref: "#/components/responses/Error"}
        "409": {$ref: "#/components/responses/Error"}
  /v1/jobs/{id}/shader:
    get:
      summary: The model of a succeeded job as a WebGL2 shader and its texture layers (the dashboard's preview)
      description: |
        btf-export's GLSL ES 3.00 text for this model (srbf_model_webgl2.glsl: the project's shader source,
        built into the server, with this model's constants; it defines filtered_model and point_lit_model),
        and the texture layers it reads: `layers[i]` is the model file's plane that layer i holds
        (proto/model-format.md; live lobes only), for every level of `levels`.
      parameters:
        - {name: id, in: path, required: true, schema: {type: string}}
        - name: filter
          in: query
          required: false
          description: "texels, parameters or auto (default: the one the fit recommends); another word: 400 bad_filter"
          schema: {type: string, enum: [auto, texels, parameters]}
      responses:
        "200":
          description: The shader
          content:
            application/json:
              schema:
                type: object
                required: [dialect, text, filter, lobes, modes, layers, levels, color]
                properties:
                  dialect: {type: string, enum: [glsl-es-3.00]}
                  text: {type: string}
                  filter: {type: string, enum: [texels, parameters]}
                  lobes: {type: integer, description: "live lobes (the shader's LOBES)"}
                  modes: {type: integer}
                  layers: {type: array, items: {type: integer}}
                  levels:
                    type: array
                    items:
                      type: object
                      properties:
                        width: {type: integer}
                        height: {type: integer}
                  color: {type: string, enum: [stored, srgb-decoded]}
        "400": {$ref: "#/components/responses/Error"}
        "401": {$ref: "#/components/responses/Error"}
        "404": {$ref: "#/components/responses/Error"}
        "409": {$ref: "#/components/responses/Error"}
  /v1/jobs/{id}/texture-map:decode:
    post:
      summary: Read a texture map of a succeeded job's model (the dashboard's preview through a map)
      description: |
        The body is a texture map file (btf-texture's OpenEXR, proto/texture-map.md), read and checked
        against the job's model as the viewer checks it (the size of the model's finest level, the
        dataset). The answer is the map as a WebGL2 page uploads it: little-endian uint32 width, height,
        then per texel, row-major from row 0, the exemplar texel's X and Y. Nothing is stored. At most
        256 MiB (413). Not a texture map: 400 bad_texture_map; a map of another model: 422
        texture_map_of_another_model.
      parameters:
        - {name: id, in: path, required: true, schema: {type: string}}
      requestBody:
        required: true
        content:
          application/octet-stream:
            schema: {type: string, format: binary}
          image/x-exr:
            schema: {type: string, format: binary}
      responses:
        "200":
          description: The map's texels
          content:
            application/octet-stream:
              schema: {type: string, format: binary}
        "400": {$ref: "#/components/responses/Error"}
        "401": {$ref: "#/components/responses/Error"}
        "404": {$ref: "#/components/responses/Error"}
        "409": {$ref: "#/components/responses/Error"}
        "413": {$ref: "#/components/responses/Error"}
        "415": {$ref: "#/components/responses/Error"}
        "422": {$ref: "#/components/responses/Error"}
  /v1/fit-options:
    get:
      summary: The fit options a job accepts (the option table of btf-fit --help), for forms
      responses:
        "200":
          description: "Every option, in help order: its JSON key, btf-fit flag, kind (integer, number, boolean, word), bounds (min, max: null for none; min_open, max_open), choices, default, help"
          content:
            application/json:
              schema:
                type: object
                required: [options]
                properties:
                  options:
                    type: array
                    items:
                      type: object
                      required: [key, flag, kind, default, help, help_text, requirement]
                      properties:
                        key: {type: string}
                        flag: {type: string}
                        kind: {type: string, enum: [integer, number, boolean, word]}
                        default: {type: string}
                        help: {type: string}
                        help_text: {type: string}
                        requirement: {type: string}
                        min: {type: number}
                        max: {type: number, nullable: true}
                        min_open: {type: boolean}
                        max_open: {type: boolean}
                        choices: {type: array, items: {type: string}}
        "401": {$ref: "#/components/responses/Error"}
components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
  responses:
    Error:
      description: A failure
      content:
        application/json:
          schema: {$ref: "#/components/schemas/Error"}
  parameters:
    PageSize:
      name: page_size
      in: query
      required: false
      description: "How many a page holds at most (default 100); out of range: 400 bad_page_size"
      schema: {type: integer, minimum: 1, maximum: 1000}
    JobPageToken:
      name: page_token
      in: query
      required: false
      description: "The next_page_token of the page before; without it (or empty), the first page. A position, not a job: valid after that job is deleted. Another form: 400 bad_page_token"
      schema: {type: string, pattern: "^[0-9]{0,18}$"}
    DatasetPageToken:
      name: page_token
      in: query
      required: false
      description: "The next_page_token of the page before; without it (or empty), the first page. A position, not a dataset: valid after that dataset is deleted. Another form: 400 bad_page_token"
      schema: {type: string, pattern: "^([0-9a-f]{2}){0,128}$"}
  schemas:
    NextPageToken:
      type: string
      description: "Present when more follow: pass it as page_token for the next page (opaque)"
    Error:
      type: object
      required: [error]
      properties:
        error:
          type: object
          required: [code, message, details]
          properties:
            code: {type: string, description: "Stable, machine-readable: unauthorized, invalid_option, not_found, ..."}
            message: {type: string, description: "What is wrong, for people"}
            details: {type: object, description: "The field, the limit, the state: whatever helps"}
    Dataset:
      type: object
      required: [id, bytes, created_at, name, format, width, height, levels, lights, views, samples, grid, summary]
      properties:
        id: {type: string, pattern: "^[0-9a-f]{64}$", description: "SHA-256 of the uploaded bytes"}
        bytes: {type: integer}
        created_at: {type: string, format: date-time}
        name: {type: string, description: "As uploaded (?name=), else the archive's own"}
        format: {type: string, enum: [bonn, manifest, ubo2014]}
        width: {type: integer}
        height: {type: integer}
        levels: {type: integer, description: "Mip levels, 0 (full resolution) to the 1x1 level"}
        lights: {type: integer}
        views: {type: integer}
        samples: {type: integer}
        grid: {type: boolean, description: "Every (light, view) pair present"}
        summary: {type: string}
    FitOptions:
      type: object
      additionalProperties: false
      description: |
        btf-fit's options (btf-fit --help); every field is optional, its default the library's.
        An unknown field, a value of the wrong type or out of range is refused (400) naming the field.
      properties:
        lobes: {type: integer, minimum: 1, maximum: 64, default: 20}
        modes: {type: integer, minimum: 1, maximum: 4, default: 3}
        reparam: {type: string, enum: [optimal, halfway, mirror], default: optimal}
        finest_level: {type: integer, minimum: 0, maximum: 31, default: 0, description: "Also at most the dataset's last level"}
        coarsest_level: {type: integer, minimum: -1, maximum: 31, default: -1, description: "-1: the 1x1 level"}
        iterations: {type: integer, minimum: 1, maximum: 1000000, default: 20}
        coarsest_iterations: {type: integer, minimum: 1, maximum: 1000000, default: 3000}
        angle_warmup: {type: integer, minimum: -1, maximum: 1000000, default: -1}
        subsample_iterations: {type: integer, minimum: 0, maximum: 1000000, default: 60}
        subsample_fraction: {type: number, exclusiveMinimum: true, minimum: 0, maximum: 1, default: 0.125}
        em_iterations: {type: integer, minimum: 0, maximum: 1000000, default: 0}
        variable_projection: {type: boolean, default: true}
        halfway_guard: {type: boolean, default: true, description: "optimal only: replace a texel by its halfway candidate (its lobes at the halfway angles, amplitudes solved for them) where that fits its data better"}
        c_mip: {type: number, minimum: 0, default: 1.0e-5}
        c_smooth: {type: number, minimum: 0, default: 0, description: "1e-4 for a model viewed with parameter filtering"}
        holdout: {type: number, minimum: 0, exclusiveMaximum: true, maximum: 1, default: 0}
        target_rms: {type: number, minimum: 0, default: 0}
        prune_rms: {type: number, minimum: 0, default: 1.0e-4}
        max_light_angle: {type: number, exclusiveMinimum: true, minimum: 0, maximum: 90, default: 90}
        max_view_angle: {type: number, exclusiveMinimum: true, minimum: 0, maximum: 90, default: 90}
        precision: {type: string, enum: [fp16, fp32], default: fp16, description: "The level store's"}
        model_precision: {type: string, enum: [fp16, fp32], default: fp32}
        tile: {type: integer, minimum: 1, maximum: 4096, default: 32}
        srgb: {type: boolean, default: false, description: "Decode 8/16-bit images from sRGB"}
        color_space: {type: string, enum: [auto, rgb, xyz], default: auto, description: "What the images' channels are: auto reads CIE XYZ where a file says so, RGB otherwise; XYZ becomes linear sRGB"}
    Progress:
      type: object
      nullable: true
      required: [stage]
      description: "Fitting: the fields of btf::FitProgress; building the level store: images done and total"
      properties:
        stage: {type: string}
        images_done: {type: integer}
        images_total: {type: integer}
        level: {type: integer}
        levels_total: {type: integer}
        level_index: {type: integer}
        tile: {type: integer}
        tiles: {type: integer}
        round: {type: integer}
        active: {type: integer}
        texels: {type: integer}
        rms: {type: number}
        done: {type: number, minimum: 0, maximum: 1}
        eta: {type: number, nullable: true, description: "Seconds left; null while unknown"}
        seconds: {type: number}
    Job:
      type: object
      required: [id, dataset, state, done, options, attempts, created_at, started_at, finished_at, cancel_requested,
                 progress, error, result]
      properties:
        id: {type: string, pattern: "^[0-9a-f]{32}$"}
        dataset: {type: string}
        state: {type: string, enum: [queued, running, succeeded, failed, cancelled]}
        done: {type: boolean, description: "succeeded, failed or cancelled"}
        options: {$ref: "#/components/schemas/FitOptions"}
        attempts: {type: integer, description: "Times started; more than 1 after a restart resumed it"}
        created_at: {type: string, format: date-time}
        started_at: {type: string, format: date-time, nullable: true}
        finished_at: {type: string, format: date-time, nullable: true}
        cancel_requested: {type: boolean}
        progress: {$ref: "#/components/schemas/Progress"}
        error:
          type: object
          nullable: true
          properties:
            code: {type: string}
            message: {type: string}
            details: {type: object}
        result:
          type: object
          nullable: true
          properties:
            model:
              type: object
              properties:
                bytes: {type: integer}
                sha256: {type: string}
                shape: {type: string}
            levels:
              type: array
              items:
                type: object
                properties:
                  level: {type: integer}
                  width: {type: integer}
                  height: {type: integer}
                  rms: {type: number}
                  holdout_rms: {type: number}
                  seconds: {type: number}
                  mean_iterations: {type: number}
                  evaluations: {type: integer, description: "objective evaluations of the level's tiles"}
                  terminations: {type: object, additionalProperties: {type: integer}, description: "texels per way their L-BFGS ended (max_iterations, function_tolerance, ...)"}
                  convergence: {type: array, items: {type: number}, description: "after each round of L-BFGS, sqrt of the mean objective over the level's texels"}
                  halfway_texels: {type: integer, description: "texels the halfway guard replaced by their halfway candidate (optimal only)"}
            seconds: {type: number}
            resumed_tiles: {type: integer}
            pruned_lobes: {type: array, items: {type: integer}}
            device: {type: string}
            store:
              type: object
              properties:
                key: {type: string}
                reused: {type: boolean}
                bytes: {type: integer}
