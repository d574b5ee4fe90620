openapi: 3.0.3
info:
  title: tubeguard
  version: 0.1.0
  description: |
    Closed-loop runs of a plant (the seed paper's coupled tanks) under a tube-based nonlinear
    MPC and a CUSUM detector, with sensor and actuator attacks. A **session** is one live
    closed-loop run that the server steps in real time (or as fast as possible, or only on
    explicit `step` commands) and that takes commands (attacks, parameter changes, pause,
    resume, step, pace) at definite steps, so that a live run can be replayed exactly.
    `POST /v1/runs` runs a scenario to completion and answers with its result.

    Documents are scenario files as specified in the project's scenario contract
    (`api/CONTRACT.md`); the server accepts two extensions of the contract:
    a top-level `pace` (sessions only) and `controller.solver`, and the result check
    `expect.max_residual`.

    **Stepping.** All engine work (every NMPC solve, every command) runs on a pool of
    stepper threads (`--steppers`, one per core by default); each session is pinned to one
    stepper for its life and takes its turn there with the others pinned to it, so its
    samples are those of its solo run. HTTP requests are served by `--threads` I/O threads
    and read snapshots, so reads never wait on a solve. A real-time step that starts more
    than one period late is counted in `tubeguard_missed_steps_total` (see `/metrics`);
    a session more than 1 s behind restarts its schedule from now instead of catching up.

    **Authentication.** When the server is started with `--token-file F`, every route but
    `GET /v1/health` needs `Authorization: Bearer TOKEN` (compared in constant time) and
    answers 401 otherwise, before any routing (so an unknown path also gives 401). Without a
    token file there is no authentication, and the server refuses to listen on anything but
    a loopback address.

    **Errors.** Every error body is an `Error` (`{"error": {"code", "message", "path"}}`),
    with `path` naming the offending field in JSON terms (`controller.horizon`,
    `attacks[0].profile.slope`, a query parameter such as `every`) or null. Any route can
    answer 400 `bad_request` to a malformed HTTP request (an HTTP/1.1 request without exactly
    one `Host` field among them), a path that is not percent-encoded UTF-8, or a malformed or
    repeated query parameter; 413 `payload_too_large` to a body over 1 MiB, 414 `uri_too_long`
    to a request target over 8 KiB, 431 `header_fields_too_large` to a request head over
    16 KiB (these three close the connection); 404 `not_found` to an unknown path; 405
    `method_not_allowed`, with an `Allow` field listing the path's methods, to any other
    method; 422 `invalid` to a query parameter the route does not take; 503 `unavailable`
    when the server is full of busy connections; 503 `recovering` (with `Retry-After: 1`)
    from every route of a session but its description while a restart is still bringing it
    back; and 500 `internal` to an unexpected failure
    (the connection is then closed; the service and its other sessions go on). Every GET
    route also answers HEAD: the same status and fields, no body. Bodies are UTF-8 JSON
    (RFC 8259): a byte-order mark, a NUL, invalid UTF-8, trailing text or a duplicate key is
    400 (a duplicate key names its field in `path`); client text quoted in a message is
    UTF-8 and cut to a bounded length.

    **Limits.** Whatever a client can make the server hold or do is bounded (defaults; each
    is a `tubeguard serve` option and configuration key):
    at most `--max-sessions` sessions (256) exist at once (429 beyond; finished sessions of
    `POST /v1/runs` are evicted first, oldest first, to make room); the model memory of every
    session, run, model check and campaign run at once (compiled models and their plants'
    work arrays) is at most `--max-model-memory` MiB (1024: 29 sessions of the largest model
    document; 429 `model_memory` beyond, a campaign's run waits); a live session keeps its
    last `--max-samples` samples (36000, one hour at 10 Hz; older ones are dropped and
    counted), a run its last 200000; `controller.horizon` at most `--max-horizon` (100);
    a run at most `--max-run-work` horizon x steps (4000000, i.e. 200000 steps at N = 20),
    and any document at most 10000000 steps; one NMPC solve at most `--solve-time-limit`
    seconds (5) and `--solve-iteration-limit` Ipopt iterations (1000), whatever
    `controller.solver` asks: a session whose solve hits the time limit fails (state
    `failed`, the reason in `failure`), the others go on; a `step` command at most 1000
    steps; a session at most 64 attacks, 100000 `series` values in all and 10000 logged
    commands (409 `limit` beyond); a model document (`plant.model` inline, `Model`) at most
    65536 bytes an expression, nesting 64, 10000 nodes, 64 params and 64 defines, 8 states,
    inputs and outputs, 100 substeps and 100000 tape entries a step (422); at most 64 open event streams per session and 256 in all
    (429), each with at most 256 KiB of events queued for a slow reader (the oldest are
    dropped); at most `--max-connections` open connections (1024): when full, the one idle
    the longest is closed to make room, or 503 if none is idle. A request must be sent whole,
    head and body, within `--request-timeout` seconds (10) of its first byte (the first one
    of a connection: of the connect), and a connection is closed after 60 s idle between
    requests; bodies are at most 1 MiB as sent (chunk framing and trailers count; 413),
    request heads 16 KiB (431), targets 8 KiB (414), each chunk-size line and the last chunk
    with its trailer 16 KiB (431); `Expect: 100-continue` gets `100 Continue` unless the
    `Content-Length` is already over the limit (413); at most 8 plots are queued (503 `busy`
    beyond).
servers:
  - url: http://127.0.0.1:8080
    description: the default `tubeguard serve --listen 127.0.0.1:8080`
security:
  - bearerAuth: []
  - {}
tags:
  - name: service
    description: health, metrics and this document
  - name: sessions
    description: live closed-loop sessions
  - name: runs
    description: scenarios run to completion
  - name: campaigns
    description: statistics over many runs (grids, seeds, detector sweeps)
  - name: models
    description: the built-in plant models
paths:
  /v1/health:
    get:
      tags: [service]
      operationId: getHealth
      summary: Liveness, version and number of sessions (never needs a token)
      security: []
      responses:
        '200':
          description: The service is up.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Health'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '500':
          $ref: '#/components/responses/Internal'
  /metrics:
    get:
      tags: [service]
      operationId: getMetrics
      summary: Prometheus metrics
      description: |
        Text exposition format 0.0.4 with these families:
        `tubeguard_sessions{state}` (gauge; state running, paused, finished, failed),
        `tubeguard_steps_total` (counter, closed-loop steps run),
        `tubeguard_alarms_total` (counter, CUSUM alarms raised),
        `tubeguard_missed_steps_total` (counter, real-time steps that started more than one
        period late),
        `tubeguard_solve_seconds` (histogram of NMPC solve times, buckets le 0.0005, 0.001,
        0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.5, +Inf; with `_sum` and `_count`),
        `tubeguard_streams` (gauge, open event streams),
        `tubeguard_stepper_sessions{stepper}` (gauge, unfinished sessions pinned to each
        stepper thread, numbered from 0),
        `tubeguard_model_memory_bytes` and `tubeguard_model_memory_limit_bytes` (gauges, the
        model memory held for sessions, runs, model checks and campaign runs, and its bound
        `--max-model-memory`),
        `tubeguard_http_requests_total{route,status}` (counter; route is the path template
        of the route table such as `/v1/sessions/{id}`, or `unknown` for any path that
        matches none, or `unauthorized`: no text of a request becomes a label).
      responses:
        '200':
          description: The metrics.
          content:
            text/plain; version=0.0.4:
              schema:
                type: string
              example: |
                # HELP tubeguard_steps_total Closed-loop steps run.
                # TYPE tubeguard_steps_total counter
                tubeguard_steps_total 1234
                # HELP tubeguard_missed_steps_total Steps that started more than a period late.
                # TYPE tubeguard_missed_steps_total counter
                tubeguard_missed_steps_total 0
        '401':
          $ref: '#/components/responses/Unauthorized'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '500':
          $ref: '#/components/responses/Internal'
  /v1/openapi.yaml:
    get:
      tags: [service]
      operationId: getOpenApi
      summary: This document
      responses:
        '200':
          description: The OpenAPI 3.0.3 description of the API, as compiled into the binary.
          content:
            application/yaml:
              schema:
                type: string
        '401':
          $ref: '#/components/responses/Unauthorized'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '500':
          $ref: '#/components/responses/Internal'
  /v1/sessions:
    get:
      tags: [sessions]
      operationId: listSessions
      summary: All sessions, ordered by id
      description: >-
        Sessions of `POST /v1/runs` are listed too, until deleted or evicted; after a restart, a
        running session still being brought back in its short form (`RecoveringSession`).
      responses:
        '200':
          description: Every session's current snapshot.
          content:
            application/json:
              schema:
                type: object
                required: [sessions]
                additionalProperties: false
                properties:
                  sessions:
                    type: array
                    items:
                      oneOf:
                        - $ref: '#/components/schemas/Session'
                        - $ref: '#/components/schemas/RecoveringSession'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '500':
          $ref: '#/components/responses/Internal'
    post:
      tags: [sessions]
      operationId: createSession
      summary: Start a live session from a scenario document
      description: |
        The document is a scenario; for a session `duration` is optional (absent or null:
        open-ended, the session runs until deleted) and a top-level `pace` sets how it is
        stepped (default 1, real time). The session starts running at once, at step 0.
        A session whose `duration` is reached becomes `finished` and keeps its samples and
        result until deleted.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/SessionScenario'
            example:
              name: paper-sensor-attack
              noise: {sensor_std: [0.002, 0.002], seed: 7}
              attacks:
                - channel: sensor
                  index: 0
                  start: 50.0
                  end: null
                  profile: {type: ramp, slope: -0.02, limit: -0.3}
              pace: 1
      responses:
        '201':
          description: Created; the body is the new session.
          headers:
            Location:
              description: The session's path, `/v1/sessions/{id}`.
              schema:
                type: string
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Session'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '429':
          $ref: '#/components/responses/TooManySessions'
        '503':
          $ref: '#/components/responses/Unavailable'
        '500':
          $ref: '#/components/responses/Internal'
  /v1/sessions/{id}:
    parameters:
      - $ref: '#/components/parameters/SessionId'
    get:
      tags: [sessions]
      operationId: getSession
      summary: One session's current snapshot
      description: >-
        The snapshot is refreshed after every step and every command. After a restart, a
        running session still being brought back is shown in a short form
        (`RecoveringSession`, state `recovering`) until it is back.
      responses:
        '200':
          description: The session.
          content:
            application/json:
              schema:
                oneOf:
                  - $ref: '#/components/schemas/Session'
                  - $ref: '#/components/schemas/RecoveringSession'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '500':
          $ref: '#/components/responses/Internal'
    delete:
      tags: [sessions]
      operationId: deleteSession
      summary: Stop and forget a session
      description: |
        Removes the session with its samples, closes its event streams and, if it belongs
        to a `POST /v1/runs` still running, answers that request with 410 `gone`.
      responses:
        '200':
          description: Deleted.
          content:
            application/json:
              schema:
                type: object
                required: [deleted]
                additionalProperties: false
                properties:
                  deleted:
                    type: string
                    description: the id of the deleted session
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '503':
          description: |
            `recovering`: the session is still being brought back after a restart (retry after
            the `Retry-After` seconds, 1), or `unavailable`: the change could not be committed to
            the state (`--state-dir`), so it was not made.
          headers:
            Retry-After:
              $ref: '#/components/headers/RetryAfter'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Error'
        '500':
          $ref: '#/components/responses/Internal'
  /v1/sessions/{id}/commands:
    parameters:
      - $ref: '#/components/parameters/SessionId'
    get:
      tags: [sessions]
      operationId: listCommands
      summary: The session's command log, oldest first
      description: Every accepted command with its answer; rejected commands are not logged.
      responses:
        '200':
          description: The log.
          content:
            application/json:
              schema:
                type: object
                required: [commands]
                additionalProperties: false
                properties:
                  commands:
                    type: array
                    items:
                      $ref: '#/components/schemas/CommandLogEntry'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '503':
          $ref: '#/components/responses/Recovering'
        '500':
          $ref: '#/components/responses/Internal'
    post:
      tags: [sessions]
      operationId: postCommand
      summary: Send one command to the session
      description: |
        The command runs on the stepper between two steps; the answer's `k` and `t` say
        where it took effect (for `attack`, the first step of the attack). A command is all
        or nothing: a rejected one changes nothing and is not logged.
        Finished and failed sessions take no commands (409). `pause` needs a running
        session, `resume` a paused one, `step` a paused one or pace `manual` (409 otherwise).

        With an `Idempotency-Key`, a command can be retried safely: a repeat with the key of a
        command the session applied (before a restart too) applies nothing and is answered with
        that command's answer, the same status and body; for a `step` command still running, 409.
        The same key with another command is 422. A rejected command leaves no key behind.
      parameters:
        - $ref: '#/components/parameters/IdempotencyKey'
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/Command'
            examples:
              attack:
                value:
                  cmd: attack
                  channel: actuator
                  index: 0
                  duration: 20
                  profile: {type: bias, value: 0.3}
              set:
                value:
                  cmd: set
                  params: {controller.tube.radius: 0.02, detector.threshold: 0.2}
              step:
                value: {cmd: step, n: 10}
      responses:
        '200':
          description: Applied.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CommandAnswer'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '409':
          $ref: '#/components/responses/Conflict'
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '503':
          description: |
            `recovering`: the session is still being brought back after a restart (retry after
            the `Retry-After` seconds, 1), or `unavailable`: the change could not be committed to
            the state (`--state-dir`), so it was not made.
          headers:
            Retry-After:
              $ref: '#/components/headers/RetryAfter'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Error'
        '500':
          $ref: '#/components/responses/Internal'
  /v1/sessions/{id}/samples:
    parameters:
      - $ref: '#/components/parameters/SessionId'
    get:
      tags: [sessions]
      operationId: getSamples
      summary: Retained samples, as JSON or CSV
      description: |
        The samples with `from <= k < to` whose `k - from` is a multiple of `every`, oldest
        first, out of those retained (a live session keeps its last `--max-samples`, default
        36000; older ones are dropped and counted). The JSON answer names the plant's states,
        outputs and inputs with their units (`names`), from its model; the samples keep their
        numbered entries.
        A parameter given with an empty value takes its default.
      parameters:
        - name: from
          in: query
          description: first step k (inclusive)
          schema:
            type: integer
            format: int64
            minimum: 0
            maximum: 1125899906842624
            default: 0
        - name: to
          in: query
          description: last step k (exclusive); default no limit (2^50)
          schema:
            type: integer
            format: int64
            minimum: 0
            maximum: 1125899906842624
            default: 1125899906842624
        - $ref: '#/components/parameters/Every'
        - name: format
          in: query
          schema:
            type: string
            enum: [json, csv]
            default: json
      responses:
        '200':
          description: The samples.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SampleList'
            text/csv:
              schema:
                type: string
                description: |
                  A header row, then one row per sample. For the coupled tanks the columns are
                  t,x1,x2,y1,y2,u,u_applied,ref1,ref2,residual,cusum,alarm,slack,ya1,ya2,ua,solver_status,iterations,attacks,tube,radius,delta,threshold,setpoint1,setpoint2,response,missed,y_age,y_lost,u_age,u_lost
                  (alarm, tube and response are 0 or 1; solver_status as in `Sample`), then
                  NAME_stat, NAME_level and NAME_alarm for each watching detector: the same
                  bytes as `tubeguard run --samples` (CONTRACT.md, "The samples CSV"). Other
                  plants have their own x, y, u, u_applied, ref, ya, ua and setpoint columns (a
                  single input is `u`, several are `u1`, `u2`, ...); for the quadruple tank
                  t,x1,x2,x3,x4,y1,y2,u1,u2,u_applied1,u_applied2,ref1,ref2,residual,cusum,alarm,slack,ya1,ya2,ua1,ua2,solver_status,iterations,attacks,tube,radius,delta,threshold,setpoint1,setpoint2,response,missed,y_age,y_lost,u_age,u_lost
              example: |
                t,x1,x2,y1,y2,u,u_applied,ref1,ref2,residual,cusum,alarm,slack,ya1,ya2,ua,solver_status,iterations,attacks,tube,radius,delta,threshold,setpoint1,setpoint2,response,missed,y_age,y_lost,u_age,u_lost
                0,0,0,-0.0003031454909542271,0.0016597941759385138,0.9999984765706001,0.9999984765706001,-0.0003031454909542271,0.0016597941759385138,0,0,0,0,0,0,0,solved,10,0,1,0.01,0.01,0.1,0.8,0.8,0,0,0,0,0,0
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '422':
          $ref: '#/components/responses/Invalid'
        '410':
          $ref: '#/components/responses/Gone'
        '500':
          $ref: '#/components/responses/Internal'
  /v1/sessions/{id}/result:
    parameters:
      - $ref: '#/components/parameters/SessionId'
    get:
      tags: [sessions]
      operationId: getResult
      summary: The session's result so far
      description: |
        The contract's result over the steps run so far; final once the session is
        finished. The `expect` checks are evaluated over the steps so far as well.
      responses:
        '200':
          description: The result.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Result'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '500':
          $ref: '#/components/responses/Internal'
  /v1/sessions/{id}/alarms:
    parameters:
      - $ref: '#/components/parameters/SessionId'
    get:
      tags: [sessions]
      operationId: getAlarms
      summary: Every alarm so far, oldest first
      responses:
        '200':
          description: The alarms.
          content:
            application/json:
              schema:
                type: object
                required: [alarms]
                additionalProperties: false
                properties:
                  alarms:
                    type: array
                    items:
                      $ref: '#/components/schemas/Alarm'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '500':
          $ref: '#/components/responses/Internal'
  /v1/sessions/{id}/measurements:
    parameters:
      - $ref: '#/components/parameters/SessionId'
    post:
      tags: [sessions]
      operationId: postMeasurement
      summary: An external plant's measurement of step k, answered with the input to apply
      description: >-
        Runs step k of a session whose plant is external (`plant.external`) on the measurement:
        sensor attacks falsify it, the controller solves, actuator attacks change the answer. A
        retry of the last k answers the same without running anything; another k is 409 with
        `expected_k`.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/Measurement'
      responses:
        '200':
          description: The input to apply.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Exchange'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '409':
          description: >-
            Not the step expected (`error.expected_k` says which), or the session is not external
            or not running.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Error'
        '422':
          $ref: '#/components/responses/Invalid'
        '429':
          description: More than `external.max_rate` measurements a second (`rate`).
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Error'
        '500':
          $ref: '#/components/responses/Internal'
  /v1/sessions/{id}/record:
    parameters:
      - $ref: '#/components/parameters/SessionId'
    get:
      tags: [sessions]
      operationId: getRecord
      summary: An external plant's recorded experiment (tubeguard replay runs it again)
      responses:
        '200':
          description: The record.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Record'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '409':
          $ref: '#/components/responses/Conflict'
        '500':
          $ref: '#/components/responses/Internal'
  /v1/sessions/{id}/plot.png:
    parameters:
      - $ref: '#/components/parameters/SessionId'
    get:
      tags: [sessions]
      operationId: getPlot
      summary: The session's report figure as a PNG image
      description: |
        Stacked panels sharing the time axis, drawn from the retained samples: attack windows
        shaded, the first alarm of each episode marked and labelled (later alarms of the
        episode as ticks), parameter changes marked, a legend per panel. Rendered off-screen
        (OSMesa) on a render thread of its own, never on the I/O threads or the stepper.
        Every parameter is optional; unknown parameters are rejected.
      parameters:
        - name: panels
          in: query
          description: >-
            Comma-separated panel names, drawn top to bottom, from levels, input, residual,
            cusum, attack and detectors (every watching detector's statistic over its threshold,
            for sessions whose scenario lists `detectors`).
          schema:
            type: string
            default: levels,residual,cusum
            example: levels,input,residual,cusum,attack,detectors
        - name: from
          in: query
          description: Start of the time window [s]; default the first retained sample.
          schema:
            type: number
        - name: to
          in: query
          description: End of the time window [s]; default the last sample.
          schema:
            type: number
        - name: inset
          in: query
          description: "A zoomed inset T0:T1 [s] of residual and CUSUM, drawn in the residual panel (the paper's Fig. 3 inset)."
          schema:
            type: string
            example: '0:5.6'
        - name: width
          in: query
          schema:
            type: integer
            minimum: 64
            maximum: 8192
            default: 1600
        - name: height
          in: query
          description: width x height is at most 16777216 pixels.
          schema:
            type: integer
            minimum: 64
            maximum: 8192
            default: 1200
        - name: scale
          in: query
          description: Size factor of text and lines (2 for high-DPI displays).
          schema:
            type: number
            minimum: 0.5
            maximum: 4
            default: 1
        - name: theme
          in: query
          schema:
            type: string
            enum: [light, dark]
            default: light
      responses:
        '200':
          description: The figure; tEXt chunks carry Title, Software and Scenario.
          headers:
            Cache-Control:
              schema:
                type: string
                example: no-store
          content:
            image/png:
              schema:
                type: string
                format: binary
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '409':
          description: '`no_samples`: the session has no samples yet.'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Error'
        '422':
          $ref: '#/components/responses/Invalid'
        '410':
          $ref: '#/components/responses/Gone'
        '500':
          $ref: '#/components/responses/Internal'
        '503':
          description: |
            `busy`: too many figures are queued for drawing (retry shortly), `unavailable`:
            this server cannot render (no OpenGL context or font), or `recovering`: the session
            is still being brought back after a restart (retry after `Retry-After`, 1 s).
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Error'
  /v1/sessions/{id}/stream:
    parameters:
      - $ref: '#/components/parameters/SessionId'
    get:
      tags: [sessions]
      operationId: streamSession
      summary: Server-Sent Events of the session, live
      description: |
        A `text/event-stream` that stays open (`Connection: close`, `Cache-Control:
        no-cache`). It opens with the comment `: stream open`, then one `state` event whose
        data is the whole `Session`, then, as they happen:

        - `sample`: one `Sample` per step whose `k` is a multiple of `every`;
        - `alarm`: an `Alarm` ({t, k, statistic});
        - `command`: a `CommandLogEntry`, for every accepted command;
        - `state`: a `StateChange` ({state, k, t}) when the session is paused, resumed,
          finished or failed.

        Every event is `event: NAME` and one `data:` line of JSON. A comment `: ping` is
        sent every 15 s. A client that reads too slowly loses the oldest events (at most
        4096 are queued), and never slows the session down. The stream ends when the
        session is deleted or the server shuts down; a finished session's stream stays open
        with pings only.
      parameters:
        - $ref: '#/components/parameters/Every'
      responses:
        '200':
          description: The event stream.
          content:
            text/event-stream:
              schema:
                type: string
              example: |
                : stream open

                event: state
                data: {"alarms":0,"attacks":1,"dt":0.1,"id":"3f2a9c0d11e4b7a5","k":12,"...":"..."}

                event: sample
                data: {"alarm":false,"cusum":0.0,"k":12,"t":1.2,"...":"..."}

                event: alarm
                data: {"k":531,"statistic":0.1043,"t":53.1}
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '422':
          $ref: '#/components/responses/Invalid'
        '429':
          description: '`too_many_streams`: the session has 64 open streams already.'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Error'
        '500':
          $ref: '#/components/responses/Internal'
  /v1/sessions/{id}/ws:
    parameters:
      - $ref: '#/components/parameters/SessionId'
    get:
      tags: [sessions]
      operationId: sessionWebSocket
      summary: An external session's exchanges over a WebSocket
      description: |
        The opening handshake of a WebSocket (RFC 6455; `Connection: Upgrade`, `Upgrade:
        websocket`, with the same token as any request), for a plant outside the process
        that sends one measurement per step without paying an HTTP request for it. Each
        text message in is one request body of `POST /v1/sessions/{id}/measurements`
        (`{"k": 17, "y": [...]}`) and is answered by one text message: that request's answer
        with its HTTP status as the first key, `{"status": 200, "k": 17, "u": [...], ...}` or
        `{"status": 409, "error": {...}}`. The same rules hold (the expected k, a retry of the
        last k answered again, the deadline, the rate). Answers come in order, one request
        in flight at a time: a message sent before the last one's answer waits.

        A binary message closes the socket with 1008 (policy), a message over 64 KiB with
        1009 (too big), text that is not UTF-8 with 1007. The server pings a socket silent
        for 30 s and closes one silent for 60 s; at shutdown it closes each with 1001 (going
        away). At most 256 are open at once.
      responses:
        '101':
          description: Switching Protocols; the connection is the WebSocket from here on.
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '426':
          description: '`upgrade_required`: a GET that is not a WebSocket handshake.'
          headers:
            Upgrade:
              schema:
                type: string
                example: websocket
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Error'
        '503':
          description: |
            `unavailable`: 256 WebSockets are open already (retry after the `Retry-After`
            seconds, 1), or `recovering`: the session is still being brought back after a
            restart.
          headers:
            Retry-After:
              $ref: '#/components/headers/RetryAfter'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Error'
        '500':
          $ref: '#/components/responses/Internal'
  /v1/runs:
    post:
      tags: [runs]
      operationId: runScenario
      summary: Run a scenario to completion and answer with its result
      description: |
        The document is a scenario as for `tubeguard run`: `duration` is required and
        `pace` is not allowed (422 with path `pace`). The run is a session stepped as fast
        as possible (pace `max`, taking turns with the other sessions) that keeps all its
        samples (up to 2000000); the request is answered when its last step is done, with
        the result plus the session's id and links. The session stays (state `finished`,
        listed, counted against `--max-sessions`) so that its samples can be fetched, until
        it is deleted or, when the server is full, evicted to make room for a new session
        (finished runs first, oldest first). Deleting it before the end answers this
        request with 410.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/Scenario'
      responses:
        '200':
          description: |
            The run finished; the body is its result. Whether the `expect` checks passed is
            in `ok` (a failed check is still a 200).
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/RunResult'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '410':
          description: The run's session was deleted before the run finished (code `gone`).
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Error'
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '429':
          $ref: '#/components/responses/TooManySessions'
        '500':
          description: |
            The run failed part way (the session's state is `failed`; the body is the result
            of the steps run, with `session` and `links`), or an internal error (an `Error`).
          content:
            application/json:
              schema:
                oneOf:
                  - $ref: '#/components/schemas/RunResult'
                  - $ref: '#/components/schemas/Error'
  /v1/campaigns:
    get:
      tags: [campaigns]
      operationId: listCampaigns
      summary: The campaigns held, oldest first (without their summaries)
      responses:
        '200':
          description: Every campaign's status.
          content:
            application/json:
              schema:
                type: object
                required: [campaigns]
                properties:
                  campaigns:
                    type: array
                    items:
                      $ref: '#/components/schemas/CampaignStatus'
        '401':
          $ref: '#/components/responses/Unauthorized'
    post:
      tags: [campaigns]
      operationId: createCampaign
      summary: Queue a campaign (a base scenario over a grid, seeds and detector sweeps)
      description: |
        The document is a campaign as for `tubeguard campaign` (api/CONTRACT.md, "Campaigns"),
        with its `base` inline: a path is 422 at `base`. Every grid point's scenario is
        validated before the answer (422 naming the field, e.g.
        `grid["controller.tube.radius"][2]`). Campaigns run one at a time, in the order they
        were posted, on `--steppers` threads at nice 19 that wait while any live session is
        being stepped: they take the CPU the sessions leave and never make them late. Bounds:
        `--max-campaign-runs` runs (default 2000), `--max-campaign-steps` steps over all
        runs (default 5000000), each run within `--max-run-work` and `--max-horizon`, each
        solve within `--solve-time-limit` and `--solve-iteration-limit`; `--max-campaigns`
        held (default 8: the oldest finished one makes room, 409 when none has finished);
        outputs within `--max-campaign-output` MB (default 64, bounded from the counts before
        anything runs), grid values of at most 1024 bytes of JSON each, and at most 64 MB of
        scenario text checked (the base's size times the grid points). Documents are checked
        on a thread of their own, four at most waiting (503 with Retry-After past that).
        With a state folder, campaigns outlive the process: finished ones are listed again,
        unfinished ones resume from their records (README, "State and recovery").
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/Campaign'
      responses:
        '201':
          description: Queued; `Location` is its URL.
          headers:
            Location:
              schema:
                type: string
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CampaignStatus'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '409':
          $ref: '#/components/responses/Conflict'
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/campaigns/{id}:
    parameters:
      - name: id
        in: path
        required: true
        schema:
          type: string
    get:
      tags: [campaigns]
      operationId: getCampaign
      summary: A campaign's progress and, once finished, its summary and output links
      responses:
        '200':
          description: The campaign.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CampaignStatus'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
    delete:
      tags: [campaigns]
      operationId: deleteCampaign
      summary: Cancel a campaign (its runs stop at their next step) and delete its outputs
      responses:
        '200':
          description: Deleted.
          content:
            application/json:
              schema:
                type: object
                required: [id, deleted, state_before]
                properties:
                  id: {type: string}
                  deleted: {type: boolean}
                  state_before: {type: string}
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
  /v1/campaigns/{id}/runs.csv:
    parameters:
      - name: id
        in: path
        required: true
        schema:
          type: string
    get:
      tags: [campaigns]
      operationId: getCampaignRuns
      summary: One row per run (api/CONTRACT.md, "runs.csv"), as `tubeguard campaign` writes it
      responses:
        '200':
          description: The runs CSV.
          content:
            text/csv:
              schema:
                type: string
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '409':
          $ref: '#/components/responses/Conflict'
  /v1/campaigns/{id}/summary.csv:
    parameters:
      - name: id
        in: path
        required: true
        schema:
          type: string
    get:
      tags: [campaigns]
      operationId: getCampaignSummaryCsv
      summary: One row per grid point and detector setting (the summary as CSV)
      responses:
        '200':
          description: The summary CSV.
          content:
            text/csv:
              schema:
                type: string
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '409':
          $ref: '#/components/responses/Conflict'
  /v1/campaigns/{id}/summary.json:
    parameters:
      - name: id
        in: path
        required: true
        schema:
          type: string
    get:
      tags: [campaigns]
      operationId: getCampaignSummaryJson
      summary: The summary (api/CONTRACT.md, "summary.json"), as `tubeguard campaign` writes it
      responses:
        '200':
          description: The summary.
          content:
            application/json:
              schema:
                type: object
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '409':
          $ref: '#/components/responses/Conflict'
  /v1/campaigns/{id}/figure.png:
    parameters:
      - name: id
        in: path
        required: true
        schema:
          type: string
      - name: name
        in: query
        required: false
        description: tradeoff (default), roc or delays; the campaign's `files.figures` lists
          those it has.
        schema:
          type: string
    get:
      tags: [campaigns]
      operationId: getCampaignFigure
      summary: A figure of a finished campaign (PNG), as `tubeguard campaign` draws it
      responses:
        '200':
          description: The figure.
          content:
            image/png:
              schema:
                type: string
                format: binary
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '409':
          $ref: '#/components/responses/Conflict'
        '422':
          $ref: '#/components/responses/Invalid'
  /v1/models:
    get:
      tags: [models]
      operationId: listModels
      summary: The built-in models, by name (what `plant.model` may name)
      description: |
        Each built-in model is a model document (api/CONTRACT.md, "Plant models") shipped with
        the server (and installed in share/tubeguard/models); a scenario names one in
        `plant.model`, or gives a document of its own there instead.
      responses:
        '200':
          description: Every built-in model, sorted by name.
          content:
            application/json:
              schema:
                type: object
                required: [models]
                properties:
                  models:
                    type: array
                    items:
                      $ref: '#/components/schemas/ModelListing'
        '401':
          $ref: '#/components/responses/Unauthorized'
  /v1/models/{name}:
    parameters:
      - name: name
        in: path
        required: true
        description: a built-in model's name, as `GET /v1/models` lists it
        schema:
          type: string
    get:
      tags: [models]
      operationId: getModel
      summary: A built-in model's document, as shipped
      responses:
        '200':
          description: The model document.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Model'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          description: '`not_found`: no built-in model of that name (path `name`; the message lists the known ones).'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Error'
  /v1/models/check:
    post:
      tags: [models]
      operationId: checkModel
      summary: The model checker (what `tubeguard model --json` prints)
      description: |
        Checks a model document, or a built-in model by name, at a setpoint: its equilibrium (a
        Newton solve on the controller's model, beside the plant's own steady input `u_ss`), the
        linearisation there (A, B, C; the eigenvalues of A, stable when every modulus is below 1),
        the ranks of the controllability matrix [B AB ..] and the observability matrix
        [C; CA; ..] (singular values below 1e-10 of the largest count as zero), and the derivative
        check: at the equilibrium, x0 and four points inside the bounds, the Jacobian against
        central differences of f and the Hessian of lambda^T f against central differences of the
        Jacobian, the worst relative error |a - b| / max(1, |a|, |b|) of each order and where it
        was. Computed outputs are checked with f, both orders: their rows join f's. Entries whose one-sided differences disagree by more than 1e-2 sit at a kink and are
        counted, not compared. Deterministic: the same body gives the same answer.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/ModelCheckRequest'
      responses:
        '200':
          description: The report.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ModelReport'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '429':
          $ref: '#/components/responses/ModelMemory'
components:
  securitySchemes:
    bearerAuth:
      type: http
      scheme: bearer
      description: |
        Only when the server runs with `--token-file F` (a token of at least 16 characters);
        `GET /v1/health` never needs it.
  parameters:
    IdempotencyKey:
      name: Idempotency-Key
      in: header
      required: false
      description: >-
        the client's name for this command, 1 to 255 visible ASCII characters (400 otherwise);
        the session keeps the newest 1,000 keys (with its commands, across restarts) for as long
        as it exists
      schema:
        type: string
        minLength: 1
        maxLength: 255
        pattern: '^[!-~]+$'
    SessionId:
      name: id
      in: path
      required: true
      description: the session's id (16 lowercase hex digits)
      schema:
        type: string
        pattern: '^[0-9a-f]{16}$'
    Every:
      name: every
      in: query
      description: every `every`-th step only
      schema:
        type: integer
        minimum: 1
        maximum: 1000000
        default: 1
  headers:
    RetryAfter:
      description: seconds to wait before asking again
      schema:
        type: integer
        example: 1
  responses:
    BadRequest:
      description: |
        `bad_request`: an empty body, malformed JSON ("malformed JSON: ..."), or a malformed
        HTTP request.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
    Unauthorized:
      description: '`unauthorized`: a token is configured and the request lacks a valid one.'
      headers:
        WWW-Authenticate:
          description: '`Bearer realm="tubeguard"` (RFC 6750)'
          schema:
            type: string
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
    NotFound:
      description: '`not_found`: no such session (path `id`), or no such route (path null).'
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
    MethodNotAllowed:
      description: |
        `method_not_allowed`: the answer of this path to any method it does not list
        (including OPTIONS; HEAD is taken wherever GET is).
      headers:
        Allow:
          description: the path's methods, e.g. `GET, HEAD, DELETE`
          schema:
            type: string
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
    Conflict:
      description: |
        `conflict`: the session's state does not allow the command (finished or failed
        sessions take none; pause needs running, resume needs paused, step needs paused or
        pace manual). `limit`: the session holds as much as it may (64 attacks, 100000
        `series` values, 10000 logged commands); `path` names the field where one applies.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
    PayloadTooLarge:
      description: '`payload_too_large`: the body is over 1 MiB; the connection is closed.'
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
    UnsupportedMediaType:
      description: '`unsupported_media_type`: the Content-Type is not application/json.'
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
    Invalid:
      description: |
        `invalid`: a field of the document or command, or a query parameter, is invalid;
        `path` names it (`controller.horizon`, `attacks[0].profile.slope`, `params.detector.delta`,
        `every`, or null for the document as a whole).
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: invalid
              message: must be between 2 and 500
              path: controller.horizon
    TooManySessions:
      description: |
        `too_many_sessions`: `--max-sessions` sessions exist already and no finished run can
        be evicted; or `model_memory` (`path` `plant.model`): the document's model does not fit
        in what `--max-model-memory` leaves beside the model memory the server holds (its
        sessions' and runs' compiled models and plants, its model checks under way, its
        campaign's runs), once the finished runs that can be are evicted. The message says the
        bytes the model needs and those held.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
    ModelMemory:
      description: |
        `model_memory` (`path` `model`): the model's bytes do not fit in what
        `--max-model-memory` leaves beside the model memory the server holds while it is
        checked.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
    Gone:
      description: |
        `gone`: the session ended before the server last restarted; its description, result,
        alarms and commands came back from the state, its samples did not (run it again with
        `POST /v1/runs` to have them).
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
    Unavailable:
      description: |
        `unavailable`: the change could not be committed to the state (`--state-dir`), so it
        was not made (a command that cannot be stored fails its session, since what is in
        memory would no longer be what a restart replays).
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
    Recovering:
      description: |
        `recovering`: the server restarted and is still bringing the session back (restoring
        its newest checkpoint and replaying from there); until then only its description
        (`GET /v1/sessions/{id}`, state `recovering`) is served. Retry after `Retry-After`.
      headers:
        Retry-After:
          $ref: '#/components/headers/RetryAfter'
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
    Internal:
      description: '`internal`: an unexpected failure.'
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
  schemas:
    Campaign:
      type: object
      description: api/CONTRACT.md, "Campaigns".
      required: [name, base]
      additionalProperties: false
      properties:
        name: {type: string, minLength: 1, maxLength: 200}
        description: {type: string}
        base:
          $ref: '#/components/schemas/Scenario'
        grid:
          type: object
          description: |
            Scenario fields by JSON path ("controller.tube.radius", "attacks[0].profile.slope"),
            each with a list of 1 to 1000 values; at most 8 axes, taken in the order of their
            paths, the last varying fastest. Not noise.seed (that is `seeds`) nor name. The
            axis "$" lists JSON merge patches (RFC 7386) of the whole scenario, objects applied
            before the other axes (a grid over plants); every point keeps the base's watching
            detectors.
          additionalProperties:
            type: array
            minItems: 1
            maxItems: 1000
        seeds:
          description: The noise seeds of each grid point (default one run with seed 0).
          oneOf:
            - type: array
              minItems: 1
              items: {type: integer, minimum: 0, maximum: 9007199254740992}
            - type: object
              required: [from, count]
              additionalProperties: false
              properties:
                from: {type: integer, minimum: 0}
                count: {type: integer, minimum: 1}
        sweeps:
          type: object
          description: |
            Per detector ("primary" or a watching detector's name), lists of its parameters
            (cusum delta and threshold; chi2 threshold and window; ewma lambda and threshold;
            stateless threshold); every combination is one more setting, labelled NAME#k,
            evaluated on each run's residual stream without simulating again. Refused for a
            detector whose alarms a response follows (`response.trigger`), and for the primary
            one when events change it.
          additionalProperties:
            type: object
            additionalProperties:
              type: array
              items: {type: number}
    CampaignStatus:
      type: object
      required: [id, name, state, runs, runs_done, progress]
      properties:
        id: {type: string}
        name: {type: string}
        state:
          type: string
          enum: [queued, running, finished, failed, cancelled]
        runs: {type: integer}
        runs_done: {type: integer}
        progress: {type: number, minimum: 0, maximum: 1}
        error: {type: string}
        summary:
          type: object
          description: summary.json (api/CONTRACT.md), once finished, when it is at most 1 MiB;
            a larger one only at files.summary_json.
        files:
          type: object
          description: Once finished, the URLs of runs.csv, summary.csv, summary.json and the
            figures.
          properties:
            runs_csv: {type: string}
            summary_csv: {type: string}
            summary_json: {type: string}
            figures:
              type: array
              items: {type: string}
    Error:
      type: object
      required: [error]
      additionalProperties: false
      properties:
        error:
          type: object
          required: [code, message, path]
          additionalProperties: false
          properties:
            code:
              type: string
              enum:
                - bad_request
                - unauthorized
                - not_found
                - method_not_allowed
                - conflict
                - gone
                - payload_too_large
                - unsupported_media_type
                - invalid
                - too_many_sessions
                - model_memory
                - too_many_streams
                - limit
                - no_samples
                - busy
                - unavailable
                - uri_too_long
                - header_fields_too_large
                - internal
            message:
              type: string
            path:
              type: string
              nullable: true
              description: the offending field or query parameter, in JSON terms
    Health:
      type: object
      required: [status, version, sessions, recovering]
      additionalProperties: false
      properties:
        status:
          type: string
          enum: [ok]
        version:
          type: string
          example: 0.1.0
        sessions:
          type: integer
          minimum: 0
          description: sessions that exist, in any state
        recovering:
          type: integer
          minimum: 0
          description: >-
            of them, those still being brought back after a restart (state `recovering`); 0
            once every running session is back
    # ---- scenario documents --------------------------------------------------------------
    Time:
      type: number
      minimum: 0
      description: plant time in seconds; comparisons use a tolerance of 1e-9 s
    PerComponent:
      description: |
        one number per component, or one number for every component. Components are the
        plant's states (plant.x0: nx), its outputs, the measured states (setpoint, Q, y_bounds,
        noise.sensor_std: ny) or its inputs (R, u_bounds: nu): coupled_tanks nx = ny = 2,
        nu = 1; quadruple_tank and quadruple_tank_nmp nx = 4, ny = 2 (tanks 1 and 2), nu = 2
      oneOf:
        - type: number
        - type: array
          items:
            type: number
    PerComponentNonNegative:
      description: one number (>= 0) per component, or one for every component
      oneOf:
        - type: number
          minimum: 0
        - type: array
          items:
            type: number
            minimum: 0
    PerComponentPositive:
      description: one number (> 0, at most 10^6) per component, or one for every component
      oneOf:
        - type: number
          exclusiveMinimum: true
          minimum: 0
          maximum: 1000000
        - type: array
          items:
            type: number
            exclusiveMinimum: true
            minimum: 0
            maximum: 1000000
    Interval:
      type: array
      description: '[lo, hi] with lo < hi'
      minItems: 2
      maxItems: 2
      items:
        type: number
    Bounds:
      description: one [lo, hi] per component, or one [lo, hi] for every component
      oneOf:
        - $ref: '#/components/schemas/Interval'
        - type: array
          items:
            $ref: '#/components/schemas/Interval'
    Penalty:
      type: number
      exclusiveMinimum: true
      minimum: 0
      nullable: true
      description: weight (> 0) of an exact L1 penalty; null makes the constraint hard
    Scenario:
      type: object
      description: |
        A scenario document as in the contract (`api/CONTRACT.md`). Unknown keys
        at the top level and inside every section are an error. Every section may be left
        out; the defaults are the contract's.
      required: [name, duration]
      additionalProperties: false
      properties:
        name:
          type: string
          minLength: 1
          maxLength: 200
        description:
          type: string
        plant:
          $ref: '#/components/schemas/Plant'
        controller:
          $ref: '#/components/schemas/Controller'
        detector:
          $ref: '#/components/schemas/Detector'
        detectors:
          type: array
          maxItems: 16
          description: watching detectors, beside the primary `detector`; they raise no primary alarm
          items:
            $ref: '#/components/schemas/WatchingDetector'
        response:
          $ref: '#/components/schemas/Response'
        noise:
          $ref: '#/components/schemas/Noise'
        attacks:
          type: array
          items:
            $ref: '#/components/schemas/Attack'
        events:
          type: array
          items:
            $ref: '#/components/schemas/Event'
        duration:
          type: number
          exclusiveMinimum: true
          minimum: 0
          description: |
            seconds of plant time; round(duration / dt) steps are run, at least 1 and at most
            10000000
        expect:
          $ref: '#/components/schemas/Expect'
    SessionScenario:
      description: |
        A scenario for a live session: `duration` is optional (absent or null: open-ended)
        and a top-level `pace` is allowed.
      type: object
      required: [name]
      additionalProperties: false
      properties:
        name:
          type: string
          minLength: 1
          maxLength: 200
        description:
          type: string
        plant:
          $ref: '#/components/schemas/Plant'
        controller:
          $ref: '#/components/schemas/Controller'
        detector:
          $ref: '#/components/schemas/Detector'
        detectors:
          type: array
          maxItems: 16
          description: watching detectors, beside the primary `detector`; they raise no primary alarm
          items:
            $ref: '#/components/schemas/WatchingDetector'
        response:
          $ref: '#/components/schemas/Response'
        noise:
          $ref: '#/components/schemas/Noise'
        attacks:
          type: array
          items:
            $ref: '#/components/schemas/Attack'
        events:
          type: array
          items:
            $ref: '#/components/schemas/Event'
        duration:
          type: number
          exclusiveMinimum: true
          minimum: 0
          nullable: true
          description: as in `Scenario`; absent or null runs until the session is deleted
        expect:
          $ref: '#/components/schemas/Expect'
        pace:
          $ref: '#/components/schemas/Pace'
    Pace:
      description: |
        How a session steps: a real-time factor f (> 0, at most 1e6; one step every dt / f
        seconds of wall time), `max` (as fast as possible, taking turns with the other
        sessions) or `manual` (only on `step` commands). Default 1.
      oneOf:
        - type: number
          exclusiveMinimum: true
          minimum: 0
          maximum: 1000000
        - type: string
          enum: [max, manual]
    Plant:
      type: object
      additionalProperties: false
      properties:
        model:
          oneOf:
            - type: string
              enum: [coupled_tanks, cstr, quadruple_tank, quadruple_tank_nmp, three_tank, two_area_lfc]
              description: a built-in model's name (`GET /v1/models` lists them)
            - $ref: '#/components/schemas/Model'
          default: coupled_tanks
          description: |
            A built-in model's name, or a model document (`Model`, inline).
            `coupled_tanks` (nx = ny = 2, nu = 1), forward Euler: h1+ = h1 + dt (alpha1 u -
            alpha2 sqrt h1), h2+ = h2 + dt alpha2 (sqrt h1 - sqrt h2).
            `quadruple_tank` (nx = 4, ny = 2, nu = 2): Johansson's quadruple-tank process
            (IEEE TCST 2000), two pumps feeding four tanks through valves gamma1, gamma2, only
            tanks 1 and 2 measured; levels normalised by the tank height, pumps by v_max,
            forward Euler, minimum-phase valves (0.70, 0.60) by default, dt 0.5 s, setpoint
            [0.6, 0.6], R [0.1, 0.1]. `quadruple_tank_nmp`: the same plant with the
            non-minimum-phase valves (0.43, 0.34) and R [1, 1] as defaults. The controller
            predicts the unmeasured tanks from plant.x0 on. For these three: levels clamped
            below at 0, a level of any tank above 1.0 is an overflow. From the literature, as
            documents with their sources (`GET /v1/models/{name}`): `three_tank` (the DTS200
            three-tank system, nx = ny = 3, nu = 2), `cstr` (Henson & Seborg's exothermic
            reactor, nx = 2, ny = 1: the temperature, nu = 1: the coolant temperature) and
            `two_area_lfc` (Saadat's two-area load-frequency control, nx = 7, ny = 3: the
            frequencies and the tie-line flow, nu = 2: the AGC set points)
        params:
          type: object
          description: |
            the model's parameters, each > 0: coupled_tanks alpha1, alpha2; the quadruple
            tank gamma1, gamma2 (valve fractions, <= 1), A1..A4 (tank cross-sections, cm^2),
            a1..a4 (outlets, cm^2), k1, k2 (pump gains, cm^3/(V s)), g (cm/s^2), height (cm),
            v_max (V). With a model document, its `params` by name (each within the
            param's min, max and sign). Unknown names are an error
          additionalProperties:
            type: number
          properties:
            alpha1:
              type: number
              exclusiveMinimum: true
              minimum: 0
              default: 1.75
            alpha2:
              type: number
              exclusiveMinimum: true
              minimum: 0
              default: 0.1544
            gamma1:
              type: number
              exclusiveMinimum: true
              minimum: 0
              maximum: 1
              description: 'default 0.70 (quadruple_tank_nmp: 0.43)'
            gamma2:
              type: number
              exclusiveMinimum: true
              minimum: 0
              maximum: 1
              description: 'default 0.60 (quadruple_tank_nmp: 0.34)'
            A1: {type: number, exclusiveMinimum: true, minimum: 0, default: 28}
            A2: {type: number, exclusiveMinimum: true, minimum: 0, default: 32}
            A3: {type: number, exclusiveMinimum: true, minimum: 0, default: 28}
            A4: {type: number, exclusiveMinimum: true, minimum: 0, default: 32}
            a1: {type: number, exclusiveMinimum: true, minimum: 0, default: 0.071}
            a2: {type: number, exclusiveMinimum: true, minimum: 0, default: 0.057}
            a3: {type: number, exclusiveMinimum: true, minimum: 0, default: 0.071}
            a4: {type: number, exclusiveMinimum: true, minimum: 0, default: 0.057}
            k1: {type: number, exclusiveMinimum: true, minimum: 0, default: 3.33}
            k2: {type: number, exclusiveMinimum: true, minimum: 0, default: 3.35}
            g: {type: number, exclusiveMinimum: true, minimum: 0, default: 981}
            height: {type: number, exclusiveMinimum: true, minimum: 0, default: 20}
            v_max: {type: number, exclusiveMinimum: true, minimum: 0, default: 10}
        dt:
          type: number
          minimum: 0.000001
          maximum: 3600
          description: step in seconds (default the model's, 0.1 for coupled_tanks, 0.5 for the quadruple tank)
        x0:
          allOf:
            - $ref: '#/components/schemas/PerComponent'
          description: initial true state, per state (default zeros)
        external:
          $ref: '#/components/schemas/External'
        recorded:
          allOf:
            - $ref: '#/components/schemas/Record'
          description: >-
            the plant is a record's measurements, replayed (a run to completion; the command
            line also takes a record file's name). Not with `external`
    External:
      type: object
      additionalProperties: false
      description: >-
        The plant is outside the process (a live session only): the model is the controller's;
        the plant sends each step's measurement (`POST /v1/sessions/{id}/measurements`, the
        WebSocket `/v1/sessions/{id}/ws`, or the server's Modbus/TCP client) and applies the input
        it is answered with. The server never steps it on its own.
      properties:
        timeout:
          type: number
          exclusiveMinimum: true
          minimum: 0
          maximum: 3600
          description: >-
            seconds after a measurement before the next step is missed (default 2 dt); then one
            missed step every dt (the safe input, else the last input held; `missed` in the
            samples and the result), until `max_missed` in a row
        safe_input:
          type: array
          items:
            type: number
          description: the input a missed step applies, one per input (default the last held)
        max_rate:
          type: number
          exclusiveMinimum: true
          minimum: 0
          maximum: 1000
          default: 1000
          description: measurements a second at most (429 `rate` past it)
        max_missed:
          type: integer
          minimum: 1
          maximum: 1000000
          default: 100
          description: misses in a row recorded before the session waits (`external.stalled`)
        modbus:
          $ref: '#/components/schemas/Modbus'
    Modbus:
      type: object
      additionalProperties: false
      required: [host, measurements, inputs]
      description: >-
        The server is the Modbus/TCP client of a PLC: it reads the measurement holding registers
        every poll, runs the step and writes the input registers; a lost connection is retried
        with back-off (0.1 s doubling to 5 s) and shown in the session's `external.modbus`.
      properties:
        host:
          type: string
          description: an IPv4 address, within the server's --modbus-allow (default loopback)
        port:
          type: integer
          minimum: 1
          maximum: 65535
          default: 502
        unit:
          type: integer
          minimum: 0
          maximum: 255
          default: 1
        measurements:
          type: array
          description: one register per output, in order
          items:
            $ref: '#/components/schemas/ModbusRegister'
        inputs:
          type: array
          description: one register per input, in order
          items:
            $ref: '#/components/schemas/ModbusRegister'
        poll:
          type: number
          minimum: 0.001
          maximum: 3600
          description: seconds between reads (default dt)
        response_timeout:
          type: number
          exclusiveMinimum: true
          minimum: 0
          maximum: 60
          description: seconds a request may take (default half the poll)
    ModbusRegister:
      type: object
      additionalProperties: false
      required: [register]
      description: raw * scale + offset is the value; an input is written as round((u - offset) / scale), clamped
      properties:
        register:
          type: integer
          minimum: 0
          maximum: 65535
          description: 0-based holding register (32-bit types take two)
        type:
          type: string
          enum: [uint16, int16, uint32, int32, float32]
          default: uint16
        scale:
          type: number
          default: 1
        offset:
          type: number
          default: 0
        word_order:
          type: string
          enum: [high, low]
          default: high
          description: which word of a 32-bit value the first register holds
    Measurement:
      type: object
      additionalProperties: false
      required: [k, y]
      properties:
        k:
          type: integer
          minimum: 0
          description: the step, the session's `external.expected_k`
        y:
          type: array
          items:
            type: number
          description: the measurement, one value per output, finite, |y| <= 1e6
        x_true:
          type: array
          items:
            type: number
          description: the plant's own state, for evaluation only (the controller never reads it)
    Exchange:
      type: object
      required: [k, u, alarm, statistic, response, missed]
      additionalProperties: false
      properties:
        k:
          type: integer
        u:
          type: array
          items:
            type: number
          description: the input to apply (after any actuator attack, saturated)
        alarm:
          type: boolean
        statistic:
          type: number
          description: the primary CUSUM's S at this step
        response:
          type: boolean
        missed:
          type: integer
          description: steps missed so far
    Record:
      type: object
      required: [format, exchanges]
      additionalProperties: false
      properties:
        format:
          type: string
          enum: [tubeguard-record]
        version:
          type: integer
          enum: [1]
        session:
          type: string
        scenario:
          type: object
          description: the session's document as sent
        commands:
          type: array
          description: the command log ({seq, k, t, command, answer})
          items:
            type: object
        exchanges:
          type: array
          description: one per step, k = 0, 1, ...
          items:
            type: object
            required: [k, u]
            additionalProperties: false
            properties:
              k:
                type: integer
              y:
                type: array
                items:
                  type: number
                description: the measurement as received (before any sensor attack); absent on a miss
              x_true:
                type: array
                items:
                  type: number
              missed:
                type: boolean
              u:
                type: array
                items:
                  type: number
                description: the input answered (on a miss, the one held)
        replay:
          type: object
    ModelCheckRequest:
      type: object
      required: [model]
      additionalProperties: false
      properties:
        model:
          description: a model document, or a built-in model's name (`GET /v1/models`)
          oneOf:
            - type: string
            - $ref: '#/components/schemas/Model'
        setpoint:
          type: array
          items: {type: number}
          description: one value per output (default the outputs' own setpoints)
    ModelReport:
      type: object
      required: [dims, states, inputs, outputs, setpoint, equilibrium, linearisation,
                 controllability, observability, derivatives]
      description: |
        The model checker's report. Named values are objects by name; `states`, `inputs` and
        `outputs` give the names in the model's order, the order of the rows and columns of A, B
        and C. A number that is not finite is null.
      properties:
        dims:
          type: object
          required: [nx, ny, nu]
          properties:
            nx: {type: integer}
            ny: {type: integer}
            nu: {type: integer}
        states: {type: array, items: {type: string}}
        inputs: {type: array, items: {type: string}}
        outputs: {type: array, items: {type: string}}
        setpoint: {$ref: '#/components/schemas/NamedValues'}
        equilibrium:
          type: object
          required: [converged, residual, iterations, x, u, u_ss]
          properties:
            converged:
              type: boolean
              description: the residual is below 1e-13 of the setpoint's scale; otherwise x and u are the nearest point found (least squares)
            residual: {type: number, nullable: true}
            iterations: {type: integer}
            x: {$ref: '#/components/schemas/NamedValues'}
            u: {$ref: '#/components/schemas/NamedValues'}
            u_ss:
              allOf:
                - $ref: '#/components/schemas/NamedValues'
              description: the plant's own steady input (the controller's u_ss), on the simulated plant's step
        linearisation:
          type: object
          required: [A, B, C, eigenvalues, spectral_radius, stable]
          properties:
            A: {$ref: '#/components/schemas/Matrix'}
            B: {$ref: '#/components/schemas/Matrix'}
            C: {$ref: '#/components/schemas/Matrix'}
            eigenvalues:
              type: array
              description: by modulus, largest first
              items:
                type: object
                required: [re, im, modulus]
                properties:
                  re: {type: number, nullable: true}
                  im: {type: number, nullable: true}
                  modulus: {type: number, nullable: true}
            spectral_radius: {type: number, nullable: true}
            stable: {type: boolean}
        controllability: {$ref: '#/components/schemas/ModelRank'}
        observability: {$ref: '#/components/schemas/ModelRank'}
        derivatives:
          type: object
          required: [points, kink_tolerance, first, second]
          properties:
            points:
              type: array
              items:
                type: object
                required: [name, x, u]
                properties:
                  name: {type: string, description: '"equilibrium", "x0" or "sample N"'}
                  x: {$ref: '#/components/schemas/NamedValues'}
                  u: {$ref: '#/components/schemas/NamedValues'}
            kink_tolerance: {type: number}
            first:
              allOf:
                - $ref: '#/components/schemas/DerivativeOrder'
              description: the Jacobian of f and of the computed outputs; an entry is d state+ / d by, or d output / d by in a computed output's row
            second:
              allOf:
                - $ref: '#/components/schemas/DerivativeOrder'
              description: the Hessian of lambda^T (f, computed outputs); an entry is d2 / d first d second
    NamedValues:
      type: object
      additionalProperties: {type: number, nullable: true}
    Matrix:
      type: array
      description: row by row
      items:
        type: array
        items: {type: number, nullable: true}
    ModelRank:
      type: object
      required: [rank, full, singular_values, tolerance]
      properties:
        rank: {type: integer}
        full: {type: boolean, description: the rank is nx}
        singular_values: {type: array, items: {type: number, nullable: true}}
        tolerance: {type: number, description: relative to the largest singular value}
    DerivativeOrder:
      type: object
      required: [worst, compared, kinks, first_kink]
      properties:
        worst:
          description: the entry of the worst relative error (null when nothing was compared)
          nullable: true
          allOf:
            - $ref: '#/components/schemas/DerivativeEntry'
        compared: {type: integer}
        kinks: {type: integer}
        first_kink:
          description: the first entry at a kink (its error is the one-sided differences' gap)
          nullable: true
          allOf:
            - $ref: '#/components/schemas/DerivativeEntry'
    DerivativeEntry:
      type: object
      required: [error, point, analytic, numeric]
      properties:
        error: {type: number, nullable: true}
        point: {type: string}
        state: {type: string}
        output: {type: string, description: a computed output's row (first order), instead of state}
        by: {type: string}
        first: {type: string}
        second: {type: string}
        analytic: {type: number, nullable: true}
        numeric: {type: number, nullable: true}
    ModelListing:
      type: object
      required: [name, summary, source, dims, states, inputs, outputs, params]
      description: what `GET /v1/models` lists of a built-in model (its document has the rest)
      properties:
        name: {type: string}
        summary: {type: string}
        source: {type: string}
        dims:
          type: object
          required: [nx, ny, nu]
          properties:
            nx: {type: integer}
            ny: {type: integer}
            nu: {type: integer}
        states:
          type: array
          items:
            $ref: '#/components/schemas/ModelName'
        inputs:
          type: array
          items:
            $ref: '#/components/schemas/ModelName'
        outputs:
          type: array
          items:
            $ref: '#/components/schemas/ModelName'
        params:
          type: array
          items:
            type: object
            required: [name, value, unit]
            properties:
              name: {type: string}
              value: {type: number, description: the default}
              unit: {type: string}
    ModelName:
      type: object
      required: [name, unit]
      properties:
        name: {type: string}
        unit: {type: string}
    ModelIdentifier:
      type: string
      pattern: '^[A-Za-z_][A-Za-z0-9_]*$'
      minLength: 1
      maxLength: 64
    ModelText:
      type: string
      maxLength: 4096
      description: free text, at most 4096 bytes
    ModelUnit:
      type: string
      maxLength: 64
      default: ''
      description: free text, at most 64 bytes (shown in the report's labels)
    Expression:
      type: string
      minLength: 1
      maxLength: 65536
      description: |
        an expression (api/CONTRACT.md, "The expression language"): numbers, names (the
        states, inputs, params, defines, `dt`, `pi`), + - * / ^, parentheses and the
        functions sqrt exp log sin cos tan tanh atan abs (one argument), pow min max (two);
        at most 65536 bytes, nesting at most 64
    OpenInterval:
      type: array
      description: '[lo, hi] with lo < hi; null is unbounded on that side'
      minItems: 2
      maxItems: 2
      items:
        type: number
        nullable: true
    Model:
      type: object
      required: [name, states, inputs, outputs, dynamics]
      additionalProperties: false
      description: |
        A plant written as a document (api/CONTRACT.md, "Plant models"): states, inputs,
        outputs, named parameters, named subexpressions and the dynamics, one expression per
        state. Names are unique across states, inputs, params and defines, and none is `dt`,
        `pi` or a function's. Errors name the JSON path and, inside an expression, the
        character (`plant.model.dynamics.ode[1]: at 14: unknown function 'sqr'`). Bounds: at
        most 10000 nodes over the document's expressions, a recorded step of at most 100000
        tape entries.
      properties:
        name:
          $ref: '#/components/schemas/ModelIdentifier'
        summary:
          $ref: '#/components/schemas/ModelText'
        source:
          $ref: '#/components/schemas/ModelText'
        dt:
          type: number
          minimum: 0.000001
          maximum: 3600
          default: 0.1
          description: the step in seconds (`plant.dt` overrides it)
        states:
          type: array
          minItems: 1
          maxItems: 8
          items:
            type: object
            required: [name]
            additionalProperties: false
            properties:
              name:
                $ref: '#/components/schemas/ModelIdentifier'
              unit:
                $ref: '#/components/schemas/ModelUnit'
              x0: {type: number, default: 0, minimum: -1000000, maximum: 1000000}
              clamp:
                allOf:
                  - $ref: '#/components/schemas/OpenInterval'
                description: the simulated plant's state never leaves it (default unbounded); x0 lies in it
              limit:
                type: number
                minimum: -1000000
                maximum: 1000000
                description: above it is a safety violation, the result's overflow (default none)
        inputs:
          type: array
          minItems: 1
          maxItems: 8
          items:
            type: object
            required: [name, bounds]
            additionalProperties: false
            properties:
              name:
                $ref: '#/components/schemas/ModelIdentifier'
              unit:
                $ref: '#/components/schemas/ModelUnit'
              bounds:
                $ref: '#/components/schemas/Interval'
              weight:
                type: number
                exclusiveMinimum: true
                minimum: 0
                maximum: 1000000000000
                default: 0.1
                description: the controller's default R
        outputs:
          type: array
          minItems: 1
          maxItems: 8
          items:
            type: object
            required: [name]
            additionalProperties: false
            properties:
              name:
                $ref: '#/components/schemas/ModelIdentifier'
              unit:
                $ref: '#/components/schemas/ModelUnit'
              expr:
                type: string
                maxLength: 65536
                description: >-
                  what the sensor reads: a state's name (default the output's name, which must
                  then be a state's), or an expression of the states, params, dt and defines, not
                  of an input (a computed output, y = h(x))
              setpoint: {type: number, default: 0, minimum: -1000000, maximum: 1000000}
              bounds:
                allOf:
                  - $ref: '#/components/schemas/OpenInterval'
                description: the controller's default y_bounds (default unbounded)
        tracked_output:
          type: string
          description: the output the tracking-error expectation watches (default the first)
        params:
          type: array
          maxItems: 64
          items:
            type: object
            required: [name, value]
            additionalProperties: false
            properties:
              name:
                $ref: '#/components/schemas/ModelIdentifier'
              value: {type: number, description: the default (finite)}
              unit:
                $ref: '#/components/schemas/ModelUnit'
              min: {type: number, description: 'inclusive; value and overrides at least this'}
              max: {type: number, description: 'inclusive; value and overrides at most this'}
              positive: {type: boolean, default: false, description: value and overrides > 0}
              source:
                $ref: '#/components/schemas/ModelText'
        defines:
          type: array
          maxItems: 64
          description: named subexpressions, each of the states, inputs, params, dt and the defines before it
          items:
            type: object
            required: [name, expr]
            additionalProperties: false
            properties:
              name:
                $ref: '#/components/schemas/ModelIdentifier'
              expr:
                $ref: '#/components/schemas/Expression'
        dynamics:
          $ref: '#/components/schemas/ModelDynamics'
        smoothing:
          type: number
          exclusiveMinimum: true
          minimum: 0
          maximum: 1000000
          default: 0.000001
          description: the smoothing of abs, min and max in the controller's copy of the model
        true_dynamics:
          allOf:
            - $ref: '#/components/schemas/ModelDynamics'
          description: the simulated plant's, for model-mismatch studies (default `dynamics`)
    ModelDynamics:
      type: object
      additionalProperties: false
      description: |
        exactly one of `ode` (dx/dt) and `map` (x+, discrete time), one expression per state in
        the states' order; `integrator` and `substeps` only with `ode`
      properties:
        ode:
          type: array
          items:
            $ref: '#/components/schemas/Expression'
        map:
          type: array
          items:
            $ref: '#/components/schemas/Expression'
        integrator:
          type: string
          enum: [euler, rk4]
          default: euler
        substeps:
          type: integer
          minimum: 1
          maximum: 100
          default: 1
    Controller:
      type: object
      additionalProperties: false
      properties:
        horizon:
          type: integer
          minimum: 2
          maximum: 500
          default: 20
        setpoint:
          allOf:
            - $ref: '#/components/schemas/PerComponent'
          description: output setpoint, per output (default the model's, [0.8, 0.8] for coupled_tanks)
        Q:
          allOf:
            - $ref: '#/components/schemas/PerComponentNonNegative'
          description: diagonal output weight, per output (default 1 each)
        R:
          allOf:
            - $ref: '#/components/schemas/PerComponentNonNegative'
          description: diagonal input weight, per input (default the model's, [0.1] for coupled_tanks)
        terminal_weight:
          type: number
          minimum: 0
          default: 10
        u_bounds:
          allOf:
            - $ref: '#/components/schemas/Bounds'
          description: hard input bounds, also the actuator's saturation (default [[0, 1]])
        y_bounds:
          allOf:
            - $ref: '#/components/schemas/Bounds'
          description: output bounds on predictions j = 1..N, per output (default [0, 1] each)
        y_bounds_penalty:
          allOf:
            - $ref: '#/components/schemas/Penalty'
          default: 10000
        tube:
          $ref: '#/components/schemas/Tube'
        solver:
          $ref: '#/components/schemas/Solver'
        estimator:
          $ref: '#/components/schemas/Estimator'
    Estimator:
      type: object
      description: |
        where the controller's initial state comes from when the outputs do not determine it:
        open_loop (the measured states from y, the others the controller's own one-step
        prediction) or ekf (an extended Kalman filter on the model, the observer residual's
        filter). process_std and sensor_std apply to ekf only: given with open_loop (or without
        a type) they are an error at their path
      additionalProperties: false
      properties:
        type:
          type: string
          enum: [open_loop, ekf]
          default: open_loop
        process_std:
          allOf:
            - $ref: '#/components/schemas/PerComponentPositive'
          description: per state, the filter's W = diag(process_std^2) (default 0.001 each)
        sensor_std:
          allOf:
            - $ref: '#/components/schemas/PerComponentPositive'
          description: per output, V = diag(sensor_std^2) (default noise.sensor_std, 0.001 where that is 0)
    Tube:
      type: object
      additionalProperties: false
      properties:
        enabled:
          type: boolean
          default: true
          description: false gives the paper's plain MPC
        radius:
          type: number
          exclusiveMinimum: true
          minimum: 0
          default: 0.01
        norm:
          type: string
          enum: [l2, linf]
          default: l2
        soft_penalty:
          allOf:
            - $ref: '#/components/schemas/Penalty'
          default: 10000
    Solver:
      type: object
      description: the solver's settings (an extension of the contract)
      additionalProperties: false
      properties:
        method:
          type: string
          enum: [ipopt, stagewise]
          default: ipopt
          description: |
            the NLP solver: Ipopt, the paper's solver and the reference, or stagewise,
            tubeguard's own stage-wise interior-point method (a Riccati-like recursion over the
            horizon's stages); linear_solver applies to Ipopt only
        max_iter:
          type: integer
          minimum: 1
          maximum: 10000
          default: 100
          description: |
            iterations per solve; with stagewise a small value bounds the work of a step (a
            real-time iteration scheme)
        tol:
          type: number
          exclusiveMinimum: true
          minimum: 0
          default: 0.000001
        max_cpu_time:
          type: number
          exclusiveMinimum: true
          minimum: 0
          maximum: 3600
          default: 10
          description: seconds; a solve that hits it is a failure
        mu_init:
          type: number
          exclusiveMinimum: true
          minimum: 0
          default: 0.00001
          description: first barrier parameter of a warm start
        warm_start:
          type: boolean
          default: true
        linear_solver:
          type: string
          enum: [ldl, mumps]
          default: ldl
          description: |
            the KKT solver inside Ipopt: tubeguard's sparse LDL^T (reentrant, so sessions step
            on every core) or MUMPS, kept for comparison
    Detector:
      type: object
      additionalProperties: false
      description: |
        CUSUM on r_k = |y_k - ref[k]|_2: S+ = max(0, S + r - delta), alarm when S+ >
        threshold, then S restarts at 0. A delta below the tube's edge is accepted with a
        warning in the result.
      properties:
        type:
          type: string
          enum: [cusum]
          default: cusum
        delta:
          type: number
          minimum: 0
          default: 0.01
        threshold:
          type: number
          exclusiveMinimum: true
          minimum: 0
          default: 0.1
    WatchingDetector:
      type: object
      required: [name, type]
      additionalProperties: false
      description: |
        One detector that watches the run beside the primary one: a residual and a statistic.
        Residuals: `tube` y_k - ref[k]; `one_step` y_k - f(y_{k-1}, u_{k-1}), the model's
        prediction from the previous measurement and the commanded input; `observer` the
        innovation of an extended Kalman filter on the controller's model, with covariance S_k.
        Statistics on |r| (Euclidean): `cusum` S+ = max(0, S + |r| - delta) > threshold;
        `stateless` |r| > threshold; `ewma` z+ = lambda |r| + (1 - lambda) z > threshold. `chi2`:
        the sum over the last `window` steps of r' Sigma^-1 r > threshold, Sigma the observer's
        S_k, else diag(sigma^2). Step 0 has no residual (statistic 0). A key that does not apply
        to the type and residual is an error.
      properties:
        name:
          type: string
          pattern: '^[a-z][a-z0-9_]{0,31}$'
          description: unique; names the samples' columns NAME_stat, NAME_level, NAME_alarm
        type:
          type: string
          enum: [cusum, chi2, stateless, ewma]
        residual:
          type: string
          enum: [tube, one_step, observer]
          default: tube
        threshold:
          type: number
          exclusiveMinimum: true
          minimum: 0
          maximum: 1e12
          description: required except for cusum (default 0.1)
        delta:
          type: number
          minimum: 0
          default: 0.01
          description: cusum only
        reset:
          type: boolean
          default: true
          description: cusum, ewma, chi2 -- restart the statistic (clear the window) after an alarm
        window:
          type: integer
          minimum: 1
          maximum: 10000
          default: 1
          description: chi2 only, in steps
        lambda:
          type: number
          exclusiveMinimum: true
          minimum: 0
          maximum: 1
          default: 0.2
          description: ewma only
        sigma:
          allOf:
            - $ref: '#/components/schemas/PerComponent'
          description: |
            chi2 on the tube or one_step residual -- per-output standard deviation of r, > 0
            (default noise.sensor_std, which then must have no zero component)
        process_std:
          allOf:
            - $ref: '#/components/schemas/PerComponent'
          description: observer only -- per-state model noise of the filter, > 0 (default 1e-3)
        sensor_std:
          allOf:
            - $ref: '#/components/schemas/PerComponent'
          description: observer only -- per-output measurement noise, > 0 (default noise.sensor_std)
    Response:
      type: object
      additionalProperties: false
      description: |
        What the loop does after an alarm of one of its `trigger` detectors (the primary one by
        default). `model`: the controller stops trusting the sensors and starts each solve from
        its own model, propagated with its commanded inputs from the last state it trusted: the
        last step, before the response engaged, at which every trigger was at rest (a CUSUM's
        statistic 0, any other statistic at most its threshold). `auto` release: back to the
        sensors once |y - x_model| <= tolerance for `hold` seconds in a row without a trigger's
        alarm.
      properties:
        mode:
          type: string
          enum: [none, model]
          default: none
        trigger:
          type: array
          minItems: 1
          uniqueItems: true
          items:
            type: string
            description: "`primary` (the scenario's `detector`) or a watching detector's name"
          default: [primary]
          description: |
            The detectors whose alarms engage the response (any one of them) and whose
            statistics anchor its model (all of them at rest). A name that is neither is a 422
            naming its index (`response.trigger[1]`); `primary` is refused beside a watching
            detector of that name.
        release:
          type: string
          enum: [auto, manual]
          default: auto
          description: manual -- only the `response` command releases it
        tolerance:
          type: number
          minimum: 0
          maximum: 1e6
          description: auto release only; default detector.delta
        hold:
          allOf:
            - $ref: '#/components/schemas/Time'
          default: 10
          description: auto release only, seconds
    AlarmChecks:
      type: object
      additionalProperties: false
      properties:
        no_alarm_before:
          $ref: '#/components/schemas/Time'
        alarm_between:
          type: array
          minItems: 2
          maxItems: 2
          items:
            type: number
            minimum: 0
        no_alarm:
          type: boolean
    Noise:
      type: object
      additionalProperties: false
      description: absent means no noise
      properties:
        sensor_std:
          allOf:
            - $ref: '#/components/schemas/PerComponentNonNegative'
          description: standard deviation of the Gaussian sensor noise, per output (default 0)
        seed:
          type: integer
          format: int64
          minimum: 0
          description: any unsigned 64-bit integer, or a non-negative integer up to 2^53
    Attack:
      type: object
      required: [channel, start, profile]
      additionalProperties: false
      description: |
        active for start <= t < end; several value attacks on one component add up; a channel
        effect (loss, gilbert_elliott, delay, dos) acts on the path's packets, every component
      properties:
        channel:
          type: string
          enum: [sensor, actuator]
        index:
          type: integer
          minimum: 0
          default: 0
          description: index into y (sensor, 0 to ny - 1) or u (actuator, 0 to nu - 1)
        start:
          $ref: '#/components/schemas/Time'
        end:
          type: number
          nullable: true
          description: '> start; null or absent: to the end of the run'
        profile:
          $ref: '#/components/schemas/Profile'
    Profile:
      description: |
        the injected signal as a function of tau = t - start, or a channel effect on the path's
        packets (loss, gilbert_elliott, delay, dos), which injects nothing
      oneOf:
        - $ref: '#/components/schemas/BiasProfile'
        - $ref: '#/components/schemas/RampProfile'
        - $ref: '#/components/schemas/SineProfile'
        - $ref: '#/components/schemas/ScaleProfile'
        - $ref: '#/components/schemas/ReplayProfile'
        - $ref: '#/components/schemas/SeriesProfile'
        - $ref: '#/components/schemas/LossProfile'
        - $ref: '#/components/schemas/GilbertElliottProfile'
        - $ref: '#/components/schemas/DelayProfile'
        - $ref: '#/components/schemas/DosProfile'
      discriminator:
        propertyName: type
        mapping:
          bias: '#/components/schemas/BiasProfile'
          ramp: '#/components/schemas/RampProfile'
          sine: '#/components/schemas/SineProfile'
          scale: '#/components/schemas/ScaleProfile'
          replay: '#/components/schemas/ReplayProfile'
          series: '#/components/schemas/SeriesProfile'
          loss: '#/components/schemas/LossProfile'
          gilbert_elliott: '#/components/schemas/GilbertElliottProfile'
          delay: '#/components/schemas/DelayProfile'
          dos: '#/components/schemas/DosProfile'
    BiasProfile:
      type: object
      required: [type, value]
      additionalProperties: false
      description: a constant
      properties:
        type:
          type: string
          enum: [bias]
        value:
          type: number
    RampProfile:
      type: object
      required: [type, slope]
      additionalProperties: false
      description: slope * tau, saturated at limit if given
      properties:
        type:
          type: string
          enum: [ramp]
        slope:
          type: number
        limit:
          type: number
          nullable: true
          description: must have the sign of the slope
    SineProfile:
      type: object
      required: [type, amplitude, period]
      additionalProperties: false
      description: amplitude * sin(2 pi tau / period + phase)
      properties:
        type:
          type: string
          enum: [sine]
        amplitude:
          type: number
        period:
          type: number
          exclusiveMinimum: true
          minimum: 0
        phase:
          type: number
          default: 0
    ScaleProfile:
      type: object
      required: [type, factor]
      additionalProperties: false
      description: the channel reads factor times its clean value
      properties:
        type:
          type: string
          enum: [scale]
        factor:
          type: number
    ReplayProfile:
      type: object
      required: [type, record_start, record_end]
      additionalProperties: false
      description: |
        plays back in a loop the clean values recorded over [record_start, record_end);
        record_end must be <= the attack's start
      properties:
        type:
          type: string
          enum: [replay]
        record_start:
          $ref: '#/components/schemas/Time'
        record_end:
          type: number
          minimum: 0
          description: '> record_start'
    SeriesProfile:
      type: object
      required: [type, values]
      additionalProperties: false
      description: one value per step from the first active step
      properties:
        type:
          type: string
          enum: [series]
        values:
          type: array
          minItems: 1
          items:
            type: number
        hold:
          type: boolean
          default: true
          description: after the list, hold the last value (true) or inject zero
    Probability:
      type: number
      minimum: 0
      maximum: 1
    LossProfile:
      type: object
      required: [type, probability]
      additionalProperties: false
      description: each packet of the path is lost independently (Bernoulli)
      properties:
        type:
          type: string
          enum: [loss]
        probability:
          $ref: '#/components/schemas/Probability'
    GilbertElliottProfile:
      type: object
      required: [type, p_good_bad, p_bad_good]
      additionalProperties: false
      description: |
        a two-state Markov chain, good at the attack's first step and stepped once before each
        packet; the packet is lost with the probability of the state it is in
      properties:
        type:
          type: string
          enum: [gilbert_elliott]
        p_good_bad:
          allOf:
            - $ref: '#/components/schemas/Probability'
          description: the probability of going from good to bad at a step
        p_bad_good:
          allOf:
            - $ref: '#/components/schemas/Probability'
          description: the probability of going from bad to good at a step
        loss_good:
          allOf:
            - $ref: '#/components/schemas/Probability'
          default: 0
          description: the loss probability in the good state
        loss_bad:
          allOf:
            - $ref: '#/components/schemas/Probability'
          default: 1
          description: the loss probability in the bad state
    DelayProfile:
      type: object
      required: [type, steps]
      additionalProperties: false
      description: |
        each packet arrives `steps` steps late, or, with max_steps, a number of steps drawn
        uniformly from steps to max_steps; several delays on one path add, capped at 100
      properties:
        type:
          type: string
          enum: [delay]
        steps:
          type: integer
          minimum: 0
          maximum: 100
        max_steps:
          type: integer
          minimum: 0
          maximum: 100
          description: '>= steps; absent: steps (a constant delay)'
    DosProfile:
      type: object
      required: [type]
      additionalProperties: false
      description: denial of service, nothing arrives on the path while it is active
      properties:
        type:
          type: string
          enum: [dos]
    Parameters:
      type: object
      minProperties: 1
      additionalProperties: false
      description: |
        Parameters a scenario event or a `set` command may change (all or nothing).
        Per-component values take one number per output or one for all.
      properties:
        controller.tube.radius:
          type: number
          exclusiveMinimum: true
          minimum: 0
        controller.tube.enabled:
          type: boolean
        controller.setpoint:
          $ref: '#/components/schemas/PerComponent'
        controller.terminal_weight:
          type: number
          minimum: 0
        controller.tube.soft_penalty:
          type: number
          exclusiveMinimum: true
          minimum: 0
        detector.delta:
          type: number
          minimum: 0
        detector.threshold:
          type: number
          exclusiveMinimum: true
          minimum: 0
        noise.sensor_std:
          $ref: '#/components/schemas/PerComponentNonNegative'
    Event:
      type: object
      required: [at, set]
      additionalProperties: false
      description: applied at the start of the first step with k dt >= at, before its measurement
      properties:
        at:
          $ref: '#/components/schemas/Time'
        set:
          $ref: '#/components/schemas/Parameters'
    Expect:
      type: object
      additionalProperties: false
      description: every key is one check of the result; the run fails if any fails
      properties:
        no_alarm_before:
          $ref: '#/components/schemas/Time'
        alarm_between:
          type: array
          minItems: 2
          maxItems: 2
          items:
            type: number
            minimum: 0
          description: '[t0, t1] with t0 <= t1; passes if any alarm falls in it'
        no_alarm:
          type: boolean
          description: true expects no alarm, false at least one
        max_true_level:
          type: number
          description: every true level stays <= this
        overflow:
          type: boolean
        max_tracking_error:
          type: object
          required: [after, value]
          additionalProperties: false
          description: '|h_c - setpoint_c| <= value for t >= after'
          properties:
            after:
              $ref: '#/components/schemas/Time'
            value:
              type: number
              minimum: 0
            component:
              type: integer
              minimum: 0
              description: |
                0-based output, 0 to ny - 1 (an extension; default the plant's tracked output:
                1, tank 2, for coupled_tanks; 0, tank 1, for the quadruple tank)
        detectors:
          type: object
          description: |
            (extension) alarm checks of watching detectors by name, reported as
            detectors.NAME.no_alarm_before and so on
          additionalProperties:
            $ref: '#/components/schemas/AlarmChecks'
        max_residual:
          type: object
          required: [value]
          additionalProperties: false
          description: (extension) every residual r_k for t >= after stays <= value
          properties:
            after:
              allOf:
                - $ref: '#/components/schemas/Time'
              default: 0
            value:
              type: number
              minimum: 0
    # ---- sessions -------------------------------------------------------------------------
    Session:
      type: object
      required:
        - id
        - name
        - state
        - pace
        - t
        - k
        - dt
        - steps
        - alarms
        - unacknowledged_alarms
        - attacks
        - parameters
        - samples
        - links
      additionalProperties: false
      properties:
        id:
          type: string
          pattern: '^[0-9a-f]{16}$'
        name:
          type: string
        state:
          $ref: '#/components/schemas/SessionState'
        pace:
          $ref: '#/components/schemas/Pace'
        t:
          type: number
          description: time of the next step, k dt
        k:
          type: integer
          format: int64
          description: steps run so far (the index of the next step)
        dt:
          type: number
        steps:
          type: integer
          format: int64
          nullable: true
          description: steps of the whole run; null for an open-ended session
        alarms:
          type: integer
          description: alarms so far
        unacknowledged_alarms:
          type: integer
          description: alarms since the last `ack_alarm`
        attacks:
          type: integer
          description: attacks of the scenario and of commands (their ids are 0..attacks-1)
        parameters:
          type: object
          description: the live values of the settable parameters
          required:
            - controller.tube.radius
            - controller.tube.enabled
            - controller.setpoint
            - controller.terminal_weight
            - controller.tube.soft_penalty
            - detector.delta
            - detector.threshold
            - noise.sensor_std
          additionalProperties: false
          properties:
            controller.tube.radius:
              type: number
            controller.tube.enabled:
              type: boolean
            controller.setpoint:
              type: array
              items:
                type: number
            controller.terminal_weight:
              type: number
            controller.tube.soft_penalty:
              type: number
              nullable: true
              description: null while the tube is a hard constraint
            detector.delta:
              type: number
            detector.threshold:
              type: number
            noise.sensor_std:
              type: array
              items:
                type: number
        samples:
          type: object
          required: [retained, dropped]
          additionalProperties: false
          properties:
            retained:
              type: integer
            dropped:
              type: integer
              description: oldest samples no longer retained
        links:
          type: object
          required: [self, commands, samples, result, alarms, stream]
          additionalProperties: false
          properties:
            self:
              type: string
              example: /v1/sessions/3f2a9c0d11e4b7a5
            commands:
              type: string
            samples:
              type: string
            result:
              type: string
            alarms:
              type: string
            stream:
              type: string
        failure:
          type: string
          description: why the session failed (state `failed` only)
        recovery:
          $ref: '#/components/schemas/Recovery'
    Recovery:
      type: object
      description: >-
        how a restart brought the session back (only on a session that was running when the
        server stopped): the checkpoint it was restored from, the steps and commands replayed
        after it, and what of its stored state could not be brought back. A loss other than
        `progress` fails the session.
      required: [replayed_steps, commands_replayed, lost]
      additionalProperties: false
      properties:
        checkpoint_k:
          type: integer
          format: int64
          nullable: true
          description: >-
            the step of the checkpoint it was restored from (with its retained samples), or
            null: replayed from the start (no checkpoint kept, or none that fits its sound rows
            or could be read back). Absent in what a version before checkpoints stored.
        replayed_steps:
          type: integer
          format: int64
          description: the steps run again, from the checkpoint (or the start) on
        commands_replayed:
          type: integer
          description: the logged commands applied again, those after the checkpoint
        lost:
          type: array
          items:
            type: object
            required: [what, reason]
            additionalProperties: false
            properties:
              what:
                type: string
                enum: [progress, commands, session]
                description: >-
                  the step it had reached (out of bounds, or stored after a damaged WAL frame),
                  logged commands (out of bounds or order, not JSON, refused, or stored after a
                  damaged WAL frame), or the session itself (stored only after a damaged WAL
                  frame; its document was read back from the WAL)
              reason:
                type: string
              k:
                type: integer
                format: int64
                description: progress only, the stored value
              seq:
                type: array
                description: commands only, their numbers
                items:
                  type: integer
    RecoveringSession:
      type: object
      description: >-
        a running session that a restart is still bringing back (restoring its newest
        checkpoint, then replaying its commands after it): the short form, until it is back and
        shown as a `Session`. Its other routes answer 503 `recovering` meanwhile.
      required: [id, name, state, pace, k, t, dt, steps, links]
      additionalProperties: false
      properties:
        id:
          type: string
        name:
          type: string
        state:
          type: string
          enum: [recovering]
        pace:
          $ref: '#/components/schemas/Pace'
        k:
          type: integer
          format: int64
          description: the step it is being brought back to (the one stored)
        t:
          type: number
        dt:
          type: number
        steps:
          type: integer
          nullable: true
        links:
          type: object
          required: [self]
          additionalProperties: false
          properties:
            self:
              type: string
    SessionState:
      type: string
      enum: [running, paused, finished, failed]
    StateChange:
      type: object
      description: data of a `state` event after the first one of a stream
      required: [state, k, t]
      additionalProperties: false
      properties:
        state:
          $ref: '#/components/schemas/SessionState'
        k:
          type: integer
          format: int64
        t:
          type: number
    Alarm:
      type: object
      required: [t, k, statistic]
      additionalProperties: false
      properties:
        t:
          type: number
        k:
          type: integer
          format: int64
        statistic:
          type: number
          description: the CUSUM statistic S that crossed the threshold
    Sample:
      type: object
      description: one closed-loop step (vectors have the plant's dimensions)
      required:
        - k
        - t
        - x
        - y
        - u
        - u_applied
        - ref
        - residual
        - cusum
        - alarm
        - slack
        - ya
        - ua
        - solver_status
        - iterations
        - attacks
        - tube
        - radius
        - delta
        - threshold
        - setpoint
        - response
        - missed
        - y_age
        - y_lost
        - u_age
        - u_lost
      additionalProperties: false
      properties:
        k:
          type: integer
          format: int64
        t:
          type: number
        x:
          type: array
          items:
            type: number
          description: true state (nx values)
        y:
          type: array
          items:
            type: number
          description: measurement of the measured states (ny values; with noise and sensor attack)
        u:
          type: array
          items:
            type: number
          description: the controller's input (nu values)
        u_applied:
          type: array
          items:
            type: number
          description: the input applied (with actuator attack, saturated)
        ref:
          type: array
          items:
            type: number
          description: the reference ref[k] (ny values)
        residual:
          type: number
        cusum:
          type: number
          description: S before any reset at this step
        alarm:
          type: boolean
        slack:
          type: number
          description: tube violation of the applied plan (0 with the tube off)
        ya:
          type: array
          items:
            type: number
          description: injected sensor attack (ny values)
        ua:
          type: array
          items:
            type: number
          description: injected actuator attack
        solver_status:
          type: string
          enum:
            - solved
            - acceptable
            - infeasible
            - direction_too_small
            - diverging
            - user_stop
            - feasible_point
            - max_iter
            - restoration_failed
            - step_error
            - max_cpu_time
            - too_few_dof
            - invalid_problem
            - invalid_option
            - invalid_number
            - unrecoverable
            - non_ipopt_exception
            - insufficient_memory
            - internal_error
            - unknown
        iterations:
          type: integer
        attacks:
          type: integer
          description: attacks active at this step, channel effects included
        tube:
          type: boolean
          description: whether the tube constraint is enabled
        radius:
          type: number
          description: tube radius epsilon in force
        delta:
          type: number
          description: CUSUM drift delta in force
        threshold:
          type: number
          description: CUSUM threshold gamma in force
        setpoint:
          type: array
          items:
            type: number
          description: setpoint in force
        response:
          type: integer
          enum: [0, 1]
          description: where this step's solve started -- 0 the sensors, 1 the model (a response)
        missed:
          type: boolean
          description: >-
            an external plant's step whose measurement did not come by the deadline: x and y are
            the controller's prediction, u the input held; always false for a simulated plant
        y_age:
          type: integer
          minimum: 0
          description: >-
            the age in steps of the measurement the controller used: 0 fresh, else k minus the
            step it was taken at (y and ref are of that step); k + 1 before any arrived
        y_lost:
          type: boolean
          description: >-
            no new measurement arrived at this step (sensor-path loss, delay or denial of service):
            y is the last one received, held
        u_age:
          type: integer
          minimum: 0
          description: >-
            the age in steps of the command the actuator applied: 0 fresh, else k minus the step
            the controller sent it at
        u_lost:
          type: boolean
          description: >-
            no new command arrived at the actuator at this step: it held the last it applied (0
            clamped to the input bounds before any arrived)
        detectors:
          type: object
          description: the watching detectors' readings by name, present when the scenario has some
          additionalProperties:
            type: object
            required: [statistic, level, alarm]
            additionalProperties: false
            properties:
              statistic:
                type: number
              level:
                type: number
                description: statistic / threshold (an alarm is level > 1)
              alarm:
                type: boolean
    SampleList:
      type: object
      required: [from, every, dropped, names, samples]
      additionalProperties: false
      properties:
        from:
          type: integer
          format: int64
        every:
          type: integer
        dropped:
          type: integer
          description: samples of the session no longer retained
        names:
          description: >-
            The names and units the plant's model gives its states, outputs and inputs, in the
            order of the samples' `x`, `y` and `u` (the samples and the CSV keep their numbered
            entries and columns: x1, y1, u1, ...).
          type: object
          required: [x, y, u]
          additionalProperties: false
          properties:
            x:
              type: array
              items:
                $ref: '#/components/schemas/PlantName'
            y:
              type: array
              items:
                $ref: '#/components/schemas/PlantName'
            u:
              type: array
              items:
                $ref: '#/components/schemas/PlantName'
          example:
            x: [{name: h1, unit: m}, {name: h2, unit: m}]
            y: [{name: h1, unit: m}, {name: h2, unit: m}]
            u: [{name: u, unit: ''}]
        samples:
          type: array
          items:
            $ref: '#/components/schemas/Sample'
    PlantName:
      description: a state, output or input of the plant's model
      type: object
      required: [name, unit]
      additionalProperties: false
      properties:
        name:
          type: string
          example: h1
        unit:
          type: string
          description: empty when the model gives none
          example: m
    # ---- commands -------------------------------------------------------------------------
    Command:
      description: one command, named by `cmd`; unknown keys are an error (422)
      oneOf:
        - $ref: '#/components/schemas/AttackCommand'
        - $ref: '#/components/schemas/StopAttackCommand'
        - $ref: '#/components/schemas/SetCommand'
        - $ref: '#/components/schemas/PauseCommand'
        - $ref: '#/components/schemas/ResumeCommand'
        - $ref: '#/components/schemas/StepCommand'
        - $ref: '#/components/schemas/PaceCommand'
        - $ref: '#/components/schemas/AckAlarmCommand'
        - $ref: '#/components/schemas/ResponseCommand'
      discriminator:
        propertyName: cmd
        mapping:
          attack: '#/components/schemas/AttackCommand'
          stop_attack: '#/components/schemas/StopAttackCommand'
          set: '#/components/schemas/SetCommand'
          pause: '#/components/schemas/PauseCommand'
          resume: '#/components/schemas/ResumeCommand'
          step: '#/components/schemas/StepCommand'
          pace: '#/components/schemas/PaceCommand'
          ack_alarm: '#/components/schemas/AckAlarmCommand'
          response: '#/components/schemas/ResponseCommand'
    AttackCommand:
      type: object
      required: [cmd, channel, profile]
      additionalProperties: false
      description: |
        Adds an attack from `start` (default now, the next step; not in the past) for
        `duration` seconds (default to the end). Error paths are the attack's fields
        (`channel`, `profile.slope`, ...).
      properties:
        cmd:
          type: string
          enum: [attack]
        channel:
          type: string
          enum: [sensor, actuator]
        index:
          type: integer
          minimum: 0
          default: 0
          description: index into y (sensor, 0 to ny - 1) or u (actuator, 0 to nu - 1)
        profile:
          $ref: '#/components/schemas/Profile'
        start:
          type: number
          minimum: 0
          description: plant time, >= the session's t
        duration:
          type: number
          exclusiveMinimum: true
          minimum: 0
    StopAttackCommand:
      type: object
      required: [cmd, id]
      additionalProperties: false
      description: ends an attack (of the scenario or of a command) from the next step
      properties:
        cmd:
          type: string
          enum: [stop_attack]
        id:
          type: integer
          minimum: 0
          description: the attack's id (0-based, scenario attacks first)
    SetCommand:
      type: object
      required: [cmd, params]
      additionalProperties: false
      description: changes parameters from the next step; error paths are `params.NAME`
      properties:
        cmd:
          type: string
          enum: [set]
        params:
          $ref: '#/components/schemas/Parameters'
    PauseCommand:
      type: object
      required: [cmd]
      additionalProperties: false
      description: stops the pacer (the session must be running)
      properties:
        cmd:
          type: string
          enum: [pause]
    ResumeCommand:
      type: object
      required: [cmd]
      additionalProperties: false
      description: restarts the pacer from now (the session must be paused)
      properties:
        cmd:
          type: string
          enum: [resume]
    StepCommand:
      type: object
      required: [cmd]
      additionalProperties: false
      description: |
        runs n steps at once (paused sessions, or pace `manual`); stops early at the end of
        the run
      properties:
        cmd:
          type: string
          enum: [step]
        n:
          type: integer
          minimum: 1
          maximum: 1000
          default: 1
    PaceCommand:
      type: object
      required: [cmd, pace]
      additionalProperties: false
      description: changes the pace; a real-time schedule restarts from now
      properties:
        cmd:
          type: string
          enum: [pace]
        pace:
          $ref: '#/components/schemas/Pace'
    AckAlarmCommand:
      type: object
      required: [cmd]
      additionalProperties: false
      description: acknowledges every alarm so far (unacknowledged_alarms goes to 0)
      properties:
        cmd:
          type: string
          enum: [ack_alarm]
    ResponseCommand:
      type: object
      required: [cmd, action]
      additionalProperties: false
      description: |
        Engages the response (the controller starts from its own model, as after an alarm with
        `response.mode` `model`) or releases it (back to the sensors), from the next step,
        whatever the scenario's mode and release rule.
      properties:
        cmd:
          type: string
          enum: [response]
        action:
          type: string
          enum: [engage, release]
    CommandAnswer:
      type: object
      description: |
        The effect of an accepted command. `cmd`, `k`, `t` and `seq` are always there; the
        others depend on the command.
      required: [cmd, k, t, seq]
      additionalProperties: false
      properties:
        cmd:
          type: string
          enum: [attack, stop_attack, set, pause, resume, step, pace, ack_alarm]
        k:
          type: integer
          format: int64
          description: |
            the step at which the command took effect (for `attack` the attack's first step;
            for `step` the step before the ones run)
        t:
          type: number
          description: the time of step k
        seq:
          type: integer
          description: the command's place in the session's log (0-based)
        id:
          type: integer
          description: '`attack`: the new attack''s id; `stop_attack`: the id stopped'
        start:
          type: number
          description: '`attack`: its start'
        end:
          type: number
          nullable: true
          description: '`attack`: its end (start + duration), or null'
        params:
          type: object
          description: '`set`: the parameters as sent'
        steps:
          type: integer
          description: '`step`: steps run'
        k_end:
          type: integer
          format: int64
          description: '`step`: the session''s k after them'
        pace:
          $ref: '#/components/schemas/Pace'
        acknowledged:
          type: integer
          description: '`ack_alarm`: the alarms acknowledged'
    CommandLogEntry:
      type: object
      required: [seq, k, t, command, answer]
      additionalProperties: false
      properties:
        seq:
          type: integer
        k:
          type: integer
          format: int64
        t:
          type: number
        command:
          $ref: '#/components/schemas/Command'
        answer:
          $ref: '#/components/schemas/CommandAnswer'
    # ---- results --------------------------------------------------------------------------
    Result:
      type: object
      description: the contract's result of a run
      required:
        - name
        - steps
        - dt
        - alarms
        - first_alarm
        - detection_delay
        - false_alarms
        - max_true_level
        - overflow
        - solver
        - expect
        - ok
        - warnings
      properties:
        name:
          type: string
        description:
          type: string
          description: the scenario's description, if it has one
        steps:
          type: integer
          format: int64
          description: steps run
        dt:
          type: number
        alarms:
          type: array
          items:
            $ref: '#/components/schemas/Alarm'
        first_alarm:
          type: number
          nullable: true
          description: t of the first alarm
        detection_delay:
          type: number
          nullable: true
          description: first alarm at or after the first attack's start, minus that start
        false_alarms:
          type: integer
          description: alarms before the first attack's start (all of them without attacks)
        max_true_level:
          type: array
          items:
            type: number
          description: per state, measured or not (four for the quadruple tank)
        overflow:
          type: object
          nullable: true
          description: the first true level (of any state) above the brim
          required: [t, k, component, level]
          additionalProperties: false
          properties:
            t:
              type: number
            k:
              type: integer
              format: int64
            component:
              type: integer
              description: 0-based state
            level:
              type: number
        solver:
          type: object
          required:
            - median_ms
            - p90_ms
            - max_ms
            - mean_iterations
            - failures
            - slack_active_steps
          additionalProperties: false
          properties:
            median_ms:
              type: number
            p90_ms:
              type: number
            max_ms:
              type: number
            mean_iterations:
              type: number
            failures:
              type: integer
            slack_active_steps:
              type: integer
              description: steps whose tube slack is above 1e-6
        expect:
          type: array
          items:
            type: object
            required: [check, ok, detail]
            additionalProperties: false
            properties:
              check:
                type: string
                description: |
                  no_alarm_before, alarm_between, no_alarm, max_true_level, overflow,
                  max_tracking_error, max_residual, detectors.NAME.no_alarm_before,
                  detectors.NAME.alarm_between, detectors.NAME.no_alarm; and solver (every solve
                  failed) or run (the run stopped early), which only fail
              ok:
                type: boolean
              detail:
                type: string
        ok:
          type: boolean
          description: every check passed
        warnings:
          type: array
          items:
            type: string
          description: valid but suspicious settings of the document
        detectors:
          type: array
          description: one entry per watching detector, in order; absent when there are none
          items:
            type: object
            required: [name, type, residual, threshold, alarm_count, alarms, first_alarm,
                       detection_delay, false_alarms]
            additionalProperties: false
            properties:
              name:
                type: string
              type:
                type: string
                enum: [cusum, chi2, stateless, ewma]
              residual:
                type: string
                enum: [tube, one_step, observer]
              threshold:
                type: number
              alarm_count:
                type: integer
              alarms:
                type: array
                maxItems: 1000
                description: the first 1000 alarms (alarm_count counts all)
                items:
                  $ref: '#/components/schemas/Alarm'
              first_alarm:
                type: number
                nullable: true
              detection_delay:
                type: number
                nullable: true
                description: first alarm at or after the first attack start, minus that start
              false_alarms:
                type: integer
                description: alarms before the first attack starts
        response:
          $ref: '#/components/schemas/RunResultResponse'
        channel:
          $ref: '#/components/schemas/RunResultChannel'
    RunResultChannel:
      type: object
      description: (in Result.channel) present when the scenario has a channel effect; per path, the steps without a new packet and those with a late one
      required: [sensor, actuator]
      additionalProperties: false
      properties:
        sensor:
          $ref: '#/components/schemas/ChannelPathSteps'
        actuator:
          $ref: '#/components/schemas/ChannelPathSteps'
    ChannelPathSteps:
      type: object
      required: [lost, late]
      additionalProperties: false
      properties:
        lost:
          type: integer
          description: steps at which no new packet arrived (the last one held)
        late:
          type: integer
          description: steps whose newest packet was sent at an earlier step
    RunResultResponse:
      type: object
      description: (in Result.response) present when the scenario has a response or a command engaged one
      required: [steps, episodes, first]
      additionalProperties: false
      properties:
        steps:
          type: integer
          description: steps solved from the model
        episodes:
          type: integer
          description: times the response engaged
        first:
          type: number
          nullable: true
          description: time of the first step solved from the model
    RunResult:
      description: the result of `POST /v1/runs`, with the session that ran it
      allOf:
        - $ref: '#/components/schemas/Result'
        - type: object
          required: [session, links]
          properties:
            session:
              type: string
              pattern: '^[0-9a-f]{16}$'
            links:
              type: object
              required: [session, samples]
              additionalProperties: false
              properties:
                session:
                  type: string
                  example: /v1/sessions/3f2a9c0d11e4b7a5
                samples:
                  type: string
                  example: /v1/sessions/3f2a9c0d11e4b7a5/samples?format=csv
