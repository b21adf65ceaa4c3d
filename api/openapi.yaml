openapi: 3.1.0
info:
  title: groundnav
  version: 0.1.0
  summary: Perception and planning for small indoor robot cars.
  description: |
    Floor segmentation, depth from a frame pair, LTL mission planning and the car's stream.
    Every error has the body `{"error": {"code": "...", "message": "..."}}`; a 503 carries
    `Retry-After`. When the server runs with a token (`--token` / `GROUNDNAV_TOKEN`) every
    `/v1` route needs `Authorization: Bearer TOKEN` (the scheme name in any case); the probes and
    `/metrics` never do. With an admin token (`--admin-token` / `GROUNDNAV_ADMIN_TOKEN`)
    `POST /v1/models/reload` needs that token instead. A method a route does not take is a 405
    `method_not_allowed` with `Allow`. Every response carries `X-Request-Id`: the request's own
    `X-Request-Id` when it sent one, else an id the server made; the server's log lines for the
    request carry the same id.
    Units: pixels, metres, radians, milliseconds. `tests/openapi.rs` in crates/groundnav-server
    checks real responses of every route against this file.
  license:
    name: MIT OR Apache-2.0
servers:
  - url: http://127.0.0.1:8080
security:
  - {}
  - bearer: []
paths:
  /healthz:
    get:
      summary: Liveness probe (the process answers).
      security: [{}]
      responses:
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "200":
          description: Alive.
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Status"}
  /readyz:
    get:
      summary: Readiness probe (503 while draining at shutdown).
      security: [{}]
      responses:
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "200":
          description: Ready for traffic.
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Status"}
        "503":
          description: Draining; stop routing here.
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Status"}
  /metrics:
    get:
      summary: Prometheus text format (0.0.4).
      description: |
        Labels are bounded: `method` is one of the nine standard methods or `other`, `route` the
        matched route template or `unmatched`, `status` the status code.
        `groundnav_requests_total{method,route,status}`, `groundnav_request_duration_seconds`
        (histogram per route), `groundnav_stage_duration_seconds` (histogram per pipeline
        stage), `groundnav_requests_in_flight`, `groundnav_requests_shed_total`,
        `groundnav_stream_frames_dropped_total`, `groundnav_stream_map_clears_total` (times a
        session forgot its far obstacles to find a plan), `groundnav_stream_contact_cells_total`
        (map cells sessions keep occupied because their car came too close),
        `groundnav_stream_partial_plans_total` (plans made for part of a mission because
        nothing on the session's map satisfied all of it), `groundnav_stream_approach_plans_total`
        (plans made only to bring a car nearer the goals closed off on its map),
        `groundnav_stream_sessions` (open), `groundnav_stream_session_memory_bytes` (the open
        sessions' maps and planners), `groundnav_jobs_stopped_at_deadline_total` (CPU jobs
        stopped early at their request's deadline), `groundnav_stream_sessions_refused_total`,
        `groundnav_stream_sessions_idle_closed_total`, `groundnav_pool_queue_depth`,
        `groundnav_pool_running`, `groundnav_build_info{version}`,
        `groundnav_models_info{version}`, and on Linux `process_resident_memory_bytes`,
        `process_cpu_seconds_total`, `process_open_fds`. The request latency histogram has
        `route` and `status` labels.
      security: [{}]
      responses:
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "200":
          description: The metrics.
          content:
            text/plain:
              schema: {type: string}
  /v1/status:
    get:
      summary: Version and load.
      responses:
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "200":
          description: Server status.
          content:
            application/json:
              schema:
                type: object
                required: [version, workers, queue, in_flight]
                properties:
                  version: {type: string}
                  workers: {type: integer, minimum: 1, description: CPU jobs run at once.}
                  queue: {type: integer, minimum: 0, description: CPU jobs that may wait before shedding.}
                  in_flight: {type: integer, description: HTTP requests in flight.}
        "401": {$ref: "#/components/responses/Unauthorized"}
  /v1/models:
    get:
      summary: The segmentation models in service.
      responses:
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "200":
          description: Model facts.
          content:
            application/json:
              schema:
                type: object
                required: [segmentation]
                properties:
                  segmentation: {$ref: "#/components/schemas/ModelInfo"}
        "401": {$ref: "#/components/responses/Unauthorized"}
  /v1/models/reload:
    post:
      summary: Re-read the model file and swap the models in (admin).
      description: |
        Requests in flight finish with the models they started with. Needs a configured
        token; without one the route answers 403 (use SIGHUP instead). A broken file is a 422
        and the old models stay in service.
      responses:
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "200":
          description: Reloaded.
          content:
            application/json:
              schema:
                type: object
                required: [reloaded, segmentation]
                properties:
                  reloaded: {type: boolean, const: true}
                  segmentation: {$ref: "#/components/schemas/ModelInfo"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "403": {$ref: "#/components/responses/Error"}
        "422": {$ref: "#/components/responses/Error"}
  /v1/segment:
    post:
      summary: Floor mask of one frame.
      parameters:
        - name: overlay
          in: query
          required: false
          description: "`1` returns a JPEG of the frame with the floor tinted green."
          schema: {type: string, enum: ["0", "1", "true", "false"]}
      requestBody:
        required: true
        description: |
          A JPEG or PNG frame (at most `--max-image-side` pixels a side); or, for the plane cue
          (pixels that follow the floor's homography from the frame before are floor, pixels
          that break it stand above the floor), `multipart/form-data` with the frame, the frame
          before it and optionally the car's motion between them and the camera. Error codes of
          the pair: `invalid_multipart` (a part missing, unknown or given twice),
          `size_mismatch`, `invalid_motion`, `invalid_camera`, `plane_cue_failed` (no motion
          given and the floor gave none), besides those of one frame.
        content:
          image/jpeg: {schema: {type: string, format: binary}}
          image/png: {schema: {type: string, format: binary}}
          application/octet-stream: {schema: {type: string, format: binary}}
          multipart/form-data:
            schema:
              type: object
              required: [frame, previous]
              properties:
                frame: {type: string, format: binary, description: The frame to segment (JPEG or PNG).}
                previous: {type: string, format: binary, description: The frame before it (JPEG or PNG, the same size).}
                motion:
                  type: string
                  description: 'JSON: {"forward_m", "left_m", "yaw_rad"}: the car''s motion from previous to frame in the car''s frame at previous (metres ahead, metres left, radians turned left; a step of at most 1 m, a turn of at most 1 rad). Absent: estimated from the near floor.'
                camera:
                  type: string
                  description: 'JSON: {"intrinsics": {"width", "height", "fx", "fy", "cx", "cy", "distortion"}, "mount": {"height_m", "pitch_rad"}}, both optional (default a 62° pinhole at the frame''s size, 0.10 m high, pitched 10° down).'
      responses:
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "200":
          description: |
            JSON by default; with `Accept: image/png` the mask itself (8-bit, 255 = floor,
            input size); with `?overlay=1` a JPEG. The `X-Model-Version` header names the models.
          headers:
            X-Model-Version:
              schema: {type: string}
          content:
            application/json:
              schema: {$ref: "#/components/schemas/SegmentResponse"}
            image/png: {schema: {type: string, format: binary}}
            image/jpeg: {schema: {type: string, format: binary}}
        "400": {$ref: "#/components/responses/Error"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "413": {$ref: "#/components/responses/Error"}
        "415": {$ref: "#/components/responses/Error"}
        "422": {$ref: "#/components/responses/Error"}
        "503": {$ref: "#/components/responses/Overloaded"}
  /v1/depth:
    post:
      summary: Depth of the first frame of a pair with a known camera motion.
      description: |
        Frames of more than 640 x 480 pixels are scaled down to that many pixels, keeping their
        aspect (with the floor mask and the intrinsics), and the answer is at that working size.
        The prior check is on: pixels whose flow the floor prior decides rather than the frames
        are invalid.
      requestBody:
        required: true
        content:
          multipart/form-data:
            schema:
              type: object
              required: [frame0, frame1]
              properties:
                frame0: {type: string, format: binary, description: First frame (JPEG or PNG).}
                frame1: {type: string, format: binary, description: Second frame, same size.}
                meta:
                  type: string
                  description: A DATASET.md meta.json (intrinsics, camera height and pitch, baseline_m, direction). Either meta, or camera and motion.
                camera:
                  type: string
                  description: 'JSON: {"intrinsics": {"width", "height", "fx", "fy", "cx", "cy"}, "mount": {"height_m", "pitch_rad"}} (mount optional, needed for floor distances).'
                motion:
                  type: string
                  description: 'JSON: {"translation_m": [right, down, forward], "rotation_rad": [rx, ry, rz]}: the second camera in the first camera''s frame.'
                floor:
                  type: string
                  format: binary
                  description: The first frame's floor mask (PNG, 255 = floor). Without it and with a mount the server segments frame0.
      responses:
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "200":
          description: "JSON by default; with `Accept: image/png` the 16-bit depth PNG (millimetres, 0 = invalid)."
          content:
            application/json:
              schema: {$ref: "#/components/schemas/DepthResponse"}
            image/png: {schema: {type: string, format: binary}}
        "400": {$ref: "#/components/responses/Error"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "413": {$ref: "#/components/responses/Error"}
        "415": {$ref: "#/components/responses/Error"}
        "422": {$ref: "#/components/responses/Error"}
        "503": {$ref: "#/components/responses/Overloaded"}
  /v1/plan:
    post:
      summary: Plan an LTL mission over named regions of a map and track it with the kinematic model.
      description: |
        The body is a scenario in the form of crates/groundnav-plan/tests/data/seed-map.json (grid
        or map, regions, formula, start, kinematics), alone or wrapped as
        `{"scenario": {...}, "map": <occupancy grid JSON>, "cycles": 1, "vehicle": "turn" | "bicycle"}`.
        Error codes: `invalid_formula`, `unsatisfiable_mission`, `unknown_region`,
        `unreachable_region` (naming the region), `invalid_scenario`, `invalid_map`, and
        `too_large` (naming the limit and the value) for a grid of more than 1,000,000 cells or
        a product of grid cells and automaton states of more than 16,000,000 nodes, refused
        before any of it is built.
      requestBody:
        required: true
        content:
          application/json:
            schema: {type: object}
      responses:
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "200":
          description: The plan, its controls, the simulated trajectory and the automaton.
          content:
            application/json:
              schema: {$ref: "#/components/schemas/PlanResponse"}
        "400": {$ref: "#/components/responses/Error"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "413": {$ref: "#/components/responses/Error"}
        "415": {$ref: "#/components/responses/Error"}
        "422": {$ref: "#/components/responses/Error"}
        "503": {$ref: "#/components/responses/Overloaded"}
  /v1/stream:
    get:
      summary: The car's WebSocket session.
      description: |
        Upgrade to a WebSocket. The client sends a text `hello` (schema StreamHello), the
        server answers `ready` (StreamServerMessage). Then the client sends binary frames:
        the 4 bytes `GNF1`, the header length as u32 little-endian, the header JSON
        (FrameHeader), then the JPEG or PNG bytes. The server answers each frame it processes
        with a `command` tagged with that frame's `seq`; frames that arrive while one is being
        processed replace each other (only the newest is kept; `frames_dropped` counts the
        rest). Errors are `error` messages; a bad hello closes the session. The messages are
        defined by crates/groundnav-protocol.
      parameters:
        - name: X-Car-Id
          in: header
          required: false
          description: The car's id, for sticky routing at a load balancer.
          schema: {type: string}
      responses:
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "101":
          description: Switching to the WebSocket protocol.
        "400":
          description: Not a WebSocket upgrade request (code `not_a_websocket_upgrade`; 426 when the Upgrade header names another protocol).
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Error"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "503": {$ref: "#/components/responses/TooManySessions"}
  /:
    get:
      summary: The web page (sessions in service, one session live, a link to try segmentation).
      description: |
        HTML embedded in the binary; it loads only `/ui/*` and talks only to this server. The
        page needs no token; when the API answers 401 it asks for the token (or takes it from
        the fragment, `/#token=TOKEN`, which the browser never sends) and keeps it in the
        tab's session storage.
      security: [{}]
      responses:
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "200":
          description: The page.
          content:
            text/html: {}
  /ui/{file}:
    get:
      summary: The web page's files (`index.html`, `app.js`, `style.css`, `segment.html`, `segment.js`).
      security: [{}]
      parameters:
        - name: file
          in: path
          required: true
          schema: {type: string}
      responses:
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "200":
          description: The file.
          content:
            text/html: {}
            text/javascript: {}
            text/css: {}
        "404":
          description: No such file (`not_found`).
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Error"}
  /v1/sessions:
    get:
      summary: The stream sessions in service.
      responses:
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "200":
          description: One entry per open session, ordered by session id.
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Sessions"}
        "401": {$ref: "#/components/responses/Unauthorized"}
  /v1/observe/{session}:
    get:
      summary: Watch one session live (read-only WebSocket).
      description: |
        Upgrade to a WebSocket. When the server has a token, send it either as
        `Authorization: Bearer TOKEN` on the upgrade or, since a browser's WebSocket cannot
        send headers, as the first text message `{"token": "TOKEN"}` within 5 s (otherwise the
        server sends `{"type": "error", "code": "unauthorized"}` and closes with 1008). The
        server then sends text messages: first `{"type": "session"}` (ObserveSession), then
        one `{"type": "observation"}` (ObserveObservation) per answered frame, at most 10 a
        second (the newest frame; frames in between are skipped), and `{"type": "ended"}` with
        close 1000 when the session ends. The observer never slows the car's session.
      parameters:
        - name: session
          in: path
          required: true
          description: The session id (`ready`'s `session`, or one from GET /v1/sessions).
          schema: {type: string}
      responses:
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "101":
          description: Switching to the WebSocket protocol.
        "400":
          description: Not a WebSocket upgrade request (`not_a_websocket_upgrade`).
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Error"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "404":
          description: No such session in service (`unknown_session`).
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Error"}
        "503":
          description: The session has 8 observers, the most it takes (`too_many_observers`); retry after `Retry-After` seconds.
          headers:
            Retry-After:
              schema: {type: integer}
          content:
            application/json:
              schema: {$ref: "#/components/schemas/Error"}
components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
  headers:
    X-Request-Id:
      description: The request's id (the client's `X-Request-Id` when given, else made by the server).
      schema: {type: string}
  responses:
    MethodNotAllowed:
      description: The route does not take this method (`method_not_allowed`); `Allow` lists those it takes.
      headers:
        Allow:
          schema: {type: string}
        X-Request-Id: {$ref: "#/components/headers/X-Request-Id"}
      content:
        application/json:
          schema: {$ref: "#/components/schemas/Error"}
    TooManySessions:
      description: |
        `too_many_sessions`: the server has `--max-sessions` stream sessions open; answered
        before the upgrade. Retry after `Retry-After` seconds.
      headers:
        Retry-After:
          schema: {type: integer}
        X-Request-Id: {$ref: "#/components/headers/X-Request-Id"}
      content:
        application/json:
          schema: {$ref: "#/components/schemas/Error"}
    Error:
      description: An error.
      headers:
        X-Request-Id: {$ref: "#/components/headers/X-Request-Id"}
      content:
        application/json:
          schema: {$ref: "#/components/schemas/Error"}
    Unauthorized:
      description: The bearer token is missing or wrong (on the reload route, the admin token when one is set).
      headers:
        X-Request-Id: {$ref: "#/components/headers/X-Request-Id"}
      content:
        application/json:
          schema: {$ref: "#/components/schemas/Error"}
    Overloaded:
      description: At capacity (`overloaded`) or too slow (`timeout`); retry after `Retry-After` seconds.
      headers:
        Retry-After:
          schema: {type: integer}
        X-Request-Id: {$ref: "#/components/headers/X-Request-Id"}
      content:
        application/json:
          schema: {$ref: "#/components/schemas/Error"}
  schemas:
    Sessions:
      type: object
      required: [sessions]
      additionalProperties: false
      properties:
        sessions:
          type: array
          items:
            type: object
            required: [session, car_id, mission, frames, uptime_s, observers]
            additionalProperties: false
            properties:
              session: {type: string}
              car_id: {type: string}
              mission: {type: string, description: The mission's formula.}
              frames: {type: integer, minimum: 0, description: Frames answered with a command.}
              uptime_s: {type: number, minimum: 0}
              observers: {type: integer, minimum: 0}
    ObserveSession:
      type: object
      required: [type, session, car_id, mission, area, regions, cell_m, frames, uptime_s]
      additionalProperties: false
      properties:
        type: {const: session}
        session: {type: string}
        car_id: {type: string}
        mission: {type: string}
        area: {$ref: "#/components/schemas/Rect"}
        regions:
          type: object
          additionalProperties: {$ref: "#/components/schemas/Rect"}
        cell_m: {type: number, minimum: 0}
        frames: {type: integer, minimum: 0}
        uptime_s: {type: number, minimum: 0}
    ObserveObservation:
      type: object
      description: |
        One answered frame. `command` is the command the car got (without its `map`); `map`
        (the fused map, as the command's) is present only when it changed since this
        observer's last one; `mask` and `latency_ms` are null for a frame the server was too
        busy to look at (the command is then a stop, reason `overloaded`). Points are room
        metres `[x, y]`.
      required: [type, seq, frames, uptime_s, pose, command, latency_ms, frame, mask, plan_m, trail_m, map_version]
      additionalProperties: false
      properties:
        type: {const: observation}
        seq: {type: integer, minimum: 0}
        frames: {type: integer, minimum: 0}
        uptime_s: {type: number, minimum: 0}
        pose: {type: object, required: [x_m, y_m, yaw_rad]}
        command: {type: object, required: [seq, steering_rad, speed_m_s, stop, reason]}
        latency_ms:
          oneOf:
            - type: "null"
            - type: object
              required: [decode, segment, map, plan, control, frame]
              additionalProperties: {type: number}
        frame:
          type: object
          required: [media_type, data_base64]
          description: The image as the car sent it.
          properties:
            media_type: {type: string, enum: [image/jpeg, image/png]}
            data_base64: {type: string}
        mask:
          oneOf:
            - type: "null"
            - type: object
              required: [width, height, png_base64, boundary_rows]
              description: |
                The floor mask as a grey-and-alpha PNG (floor opaque), and per column the row
                where the floor seen from the bottom ends (the free-space boundary).
              properties:
                width: {type: integer, minimum: 1}
                height: {type: integer, minimum: 1}
                png_base64: {type: string}
                boundary_rows: {type: array, items: {type: integer, minimum: 0}}
        plan_m: {type: array, items: {type: array, minItems: 2, maxItems: 2}, description: The plan still ahead.}
        trail_m: {type: array, items: {type: array, minItems: 2, maxItems: 2}, description: Where the car has been.}
        map_version: {oneOf: [{type: "null"}, {type: integer, minimum: 1}]}
        map: {type: object, required: [width, height, resolution_m, origin_m, rows]}
    Status:
      type: object
      required: [status]
      properties:
        status: {type: string, enum: [ok, ready, draining]}
    Error:
      type: object
      required: [error]
      additionalProperties: false
      properties:
        error:
          type: object
          required: [code, message]
          additionalProperties: false
          properties:
            code: {type: string, description: Stable machine-readable code.}
            message: {type: string, description: What went wrong; names the field where there is one.}
    ModelInfo:
      type: object
      required: [version, source, loaded_at_unix_s, format_version, datasets, images, cv_accuracy, cv_log_loss, kde_bandwidth, created_by]
      properties:
        version: {type: string, description: 16 hex digits of the model file's content hash.}
        source: {type: string, description: "`embedded` or the model file's path."}
        loaded_at_unix_s: {type: integer}
        format_version: {type: integer}
        datasets: {type: array, items: {type: string}}
        images: {type: integer}
        cv_accuracy: {type: number}
        cv_log_loss: {type: number}
        kde_bandwidth: {type: number}
        created_by: {type: string}
    StageTimings:
      type: object
      required: [resize_ms, slic_ms, features_ms, svm_kde_ms, geometry_ms, canny_ms, fusion_ms, gmm_ms, cut_ms, output_ms, total_ms]
      properties:
        resize_ms: {type: number}
        slic_ms: {type: number}
        features_ms: {type: number}
        svm_kde_ms: {type: number}
        geometry_ms: {type: number, description: The geometry cue, Canny included.}
        canny_ms: {type: number, description: Canny's share of geometry_ms.}
        fusion_ms: {type: number}
        gmm_ms: {type: array, items: {type: number}, description: Per GMM + cut round.}
        cut_ms: {type: array, items: {type: number}}
        output_ms: {type: number}
        total_ms: {type: number}
    SegmentResponse:
      type: object
      required: [width, height, ground_fraction, free_space_rows, mask_png_base64, working_size, timings_ms, model_version]
      properties:
        width: {type: integer, description: Input width, pixels.}
        height: {type: integer, description: Input height, pixels.}
        ground_fraction: {type: number, minimum: 0, maximum: 1}
        free_space_rows:
          type: array
          items: {type: integer, minimum: 0}
          description: Per column, the top row of the bottom run of floor pixels (height when the bottom pixel is not floor).
        mask_png_base64: {type: string, description: The mask as an 8-bit PNG (255 = floor), base64.}
        working_size: {type: array, items: {type: integer}, minItems: 2, maxItems: 2}
        timings_ms:
          type: object
          required: [decode, stages]
          properties:
            decode: {type: number}
            stages: {$ref: "#/components/schemas/StageTimings"}
        model_version: {type: string}
        plane_cue:
          type: object
          description: Only when the previous frame was given.
          required: [motion, estimated, coverage, ms]
          properties:
            motion:
              type: object
              required: [forward_m, left_m, yaw_rad]
              properties:
                forward_m: {type: number}
                left_m: {type: number}
                yaw_rad: {type: number}
            estimated: {type: boolean, description: The motion was estimated from the near floor (none was given).}
            coverage: {type: number, minimum: 0, maximum: 1, description: Share of the cue's pixels with a weight above 0.5.}
            ms: {type: number, description: The cue's time (the estimate included), milliseconds.}
    ColumnDistance:
      type: object
      required: [column, boundary, flat_floor_m, flow_m, relative_difference, agree]
      properties:
        column: {type: integer}
        boundary: {description: Where the column's floor ends.}
        flat_floor_m: {type: [number, "null"], description: Distance to the boundary by the flat-floor geometry, metres.}
        flat_floor_point: {description: The boundary's floor point (camera ground frame, metres), or null.}
        flow_m: {type: [number, "null"], description: Distance from flow depth, metres.}
        relative_difference: {type: [number, "null"]}
        agree: {type: boolean}
    DepthResponse:
      type: object
      required: [width, height, valid_fraction, depth_png_base64, confidence_png_base64, columns, timings_ms, model_version]
      properties:
        width: {type: integer}
        height: {type: integer}
        valid_fraction: {type: number, minimum: 0, maximum: 1}
        depth_png_base64: {type: string, description: 16-bit PNG, millimetres along the optical axis, 0 = invalid; base64.}
        confidence_png_base64: {type: string, description: 8-bit PNG, confidence times 255; base64.}
        columns:
          type: [array, "null"]
          items: {$ref: "#/components/schemas/ColumnDistance"}
          description: Per column (needs a camera mount), else null.
        timings_ms:
          type: object
          required: [decode, floor_mask, depth]
          properties:
            decode: {type: number}
            floor_mask: {type: number}
            depth: {type: number}
        model_version: {type: string}
    PlanResponse:
      type: object
      required: [report, path, controls, trajectory, automaton]
      properties:
        report:
          type: object
          required: [name, formula, automaton_states, automaton_edges, prefix_cells, cycle_cells, path_length_m, completed, regions_visited, collisions, timings]
          properties:
            name: {type: string}
            formula: {type: string}
            automaton_states: {type: integer}
            automaton_edges: {type: integer}
            prefix_cells: {type: integer}
            cycle_cells: {type: integer}
            path_length_m: {type: number}
            completed: {type: boolean}
            regions_visited: {type: array, items: {type: string}}
            collisions: {type: integer}
            timings:
              type: object
              required: [translate_ms, search_ms, track_ms, total_ms]
              properties:
                translate_ms: {type: number}
                search_ms: {type: number}
                track_ms: {type: number}
                total_ms: {type: number}
        path:
          type: object
          required: [prefix, cycle]
          properties:
            prefix: {type: array, items: {type: array, items: {type: integer}, minItems: 2, maxItems: 2}, description: "Cells [col, row] from the start to the accepting cell."}
            cycle: {type: array, items: {type: array, items: {type: integer}, minItems: 2, maxItems: 2}}
        controls:
          type: array
          items:
            type: object
            required: [t_s, speed_m_s, input_rad]
            properties:
              t_s: {type: number}
              speed_m_s: {type: number}
              input_rad: {type: number, description: Turn (turn model) or steering angle (bicycle), radians.}
        trajectory:
          type: array
          items:
            type: object
            required: [t_s, pose]
            properties:
              t_s: {type: number}
              pose:
                type: object
                required: [x_m, y_m, heading_rad]
                properties:
                  x_m: {type: number}
                  y_m: {type: number}
                  heading_rad: {type: number}
        automaton:
          type: object
          required: [propositions, num_states, initial, accepting, edges]
          properties:
            propositions: {type: array, items: {type: string}}
            num_states: {type: integer}
            initial: {type: integer}
            accepting: {type: array, items: {type: integer}}
            edges:
              type: array
              items:
                type: object
                required: [from, to, guard, cubes]
                properties:
                  from: {type: integer}
                  to: {type: integer}
                  guard: {type: string}
                  cubes: {type: array, items: {type: object, required: [pos, neg]}}
    Pose:
      type: object
      required: [x_m, y_m, yaw_rad]
      properties:
        x_m: {type: number}
        y_m: {type: number}
        yaw_rad: {type: number, description: Radians from +x towards +y.}
    Rect:
      type: object
      required: [min_x_m, min_y_m, max_x_m, max_y_m]
      properties:
        min_x_m: {type: number}
        min_y_m: {type: number}
        max_x_m: {type: number}
        max_y_m: {type: number}
    StreamHello:
      type: object
      required: [type, protocol, car_id, camera, mission]
      properties:
        type: {const: hello}
        protocol: {type: integer, const: 1}
        car_id: {type: string}
        camera:
          type: object
          required: [width, height, fx, fy, cx, cy, height_m, pitch_rad]
          properties:
            width: {type: integer}
            height: {type: integer}
            fx: {type: number}
            fy: {type: number}
            cx: {type: number}
            cy: {type: number}
            height_m: {type: number}
            pitch_rad: {type: number}
            max_pan_rad:
              type: [number, "null"]
              minimum: 0
              maximum: 1.5
              description: "How far a pan servo turns the camera either way, radians. Absent: a fixed camera; when set, every command carries camera_pan_rad."
        mission:
          type: object
          required: [formula, regions, area]
          properties:
            formula: {type: string}
            regions: {type: object, additionalProperties: {$ref: "#/components/schemas/Rect"}}
            area: {$ref: "#/components/schemas/Rect"}
            cell_m: {type: [number, "null"]}
        vehicle:
          type: [object, "null"]
          required: [wheelbase_m, max_steer_rad, speed_m_s, radius_m]
          properties:
            wheelbase_m: {type: number}
            max_steer_rad: {type: number}
            speed_m_s: {type: number}
            radius_m: {type: number}
    FrameHeader:
      type: object
      required: [seq, pose]
      properties:
        seq: {type: integer, minimum: 0}
        pose: {$ref: "#/components/schemas/Pose"}
        captured_ms: {type: [integer, "null"]}
        camera_pan_rad:
          type: [number, "null"]
          description: "Where the camera pointed, radians from the car's heading, positive to the left; within the hello's camera.max_pan_rad (0 without one), else error bad_frame. Absent: straight ahead."
        pose_source:
          type: [string, "null"]
          enum: [truth, encoders, encoders_gyro, commands, commands_gyro, none, null]
          description: "Where pose came from. truth, encoders (wheel encoders) and encoders_gyro (encoders and a gyro) (and absent): used as it is; commands (dead-reckoned from the commands the car applied), commands_gyro (the commanded distance, a gyro's heading) and none (pose is only the start): the server fuses its floor visual odometry with it and sends pose_estimate and pose_quality."
    StreamCommand:
      type: object
      required: [type, seq, steering_rad, speed_m_s, stop, reason, goals_reached, plan_version, frames_dropped, server_ms]
      properties:
        type: {const: command}
        seq: {type: integer}
        steering_rad: {type: number, description: Positive turns left (towards +yaw).}
        speed_m_s: {type: number, description: "Metres per second; negative reverses (reason reversing); 0 when stop."}
        stop: {type: boolean}
        reason: {type: string, description: "tracking, replanned, reversing, escaping, done, no_path, blocked, outside_area, overloaded, internal"}
        goals_reached: {type: array, items: {type: string}}
        next_goal: {type: [string, "null"]}
        plan_version: {type: integer}
        frames_dropped: {type: integer}
        server_ms: {type: number}
        captured_ms: {type: [integer, "null"]}
        camera_pan_rad:
          type: [number, "null"]
          description: "Where to point the camera, radians from the car's heading, positive to the left (the plan about 0.6 m ahead while driving forwards, 0 otherwise). Only when the hello declared camera.max_pan_rad."
        pose_estimate:
          description: "The session's pose estimate at this frame (the pose it mapped and planned on). Only when the frame's pose_source was commands or none."
          oneOf:
            - {$ref: "#/components/schemas/Pose"}
            - {type: "null"}
        pose_quality:
          type: [number, "null"]
          description: "Trust in this frame's motion estimate, 0..1: the visual odometry's inlier fraction when used, 0 when the car's pose alone gave the motion. With pose_estimate."
        map:
          type: [object, "null"]
          description: The session's fused map (every few frames and on stop), as an occupancy grid.
    StreamServerMessage:
      oneOf:
        - type: object
          required: [type, session, protocol, models_version]
          properties:
            type: {const: ready}
            session: {type: string}
            protocol: {type: integer}
            models_version: {type: string}
        - {$ref: "#/components/schemas/StreamCommand"}
        - type: object
          required: [type, code, message]
          properties:
            type: {const: error}
            code: {type: string}
            message: {type: string}
            seq: {type: [integer, "null"]}
