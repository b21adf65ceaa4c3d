//! api/openapi.yaml is the contract: every route the spec names is called on the real server,
//! and every response's status, media type and JSON body are checked against the spec, with a
//! small JSON Schema validator (the subset the spec uses: `$ref`, `type`, `const`, `enum`,
//! `required`, `properties`, `additionalProperties`, `items`, `minItems`, `maxItems`,
//! `minimum`, `maximum`, `oneOf`).

mod support;

use futures_util::{SinkExt, StreamExt};
use groundnav_server::ServerConfig;
use serde_json::{Map, Value};
use std::collections::BTreeSet;
use std::path::PathBuf;
use support::{Resp, multipart, request, start};
use tokio_tungstenite::tungstenite::Message;
use yaml_rust2::{Yaml, YamlLoader};

fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

fn to_json(y: &Yaml) -> Value {
    match y {
        Yaml::Real(s) => s.parse::<f64>().map(Value::from).unwrap_or(Value::Null),
        Yaml::Integer(i) => Value::from(*i),
        Yaml::String(s) => Value::from(s.clone()),
        Yaml::Boolean(b) => Value::from(*b),
        Yaml::Array(a) => Value::Array(a.iter().map(to_json).collect()),
        Yaml::Hash(h) => {
            let mut m = Map::new();
            for (k, v) in h {
                let key = match k {
                    Yaml::String(s) => s.clone(),
                    Yaml::Integer(i) => i.to_string(),
                    other => panic!("unsupported YAML key {other:?}"),
                };
                m.insert(key, to_json(v));
            }
            Value::Object(m)
        }
        Yaml::Null => Value::Null,
        other => panic!("unsupported YAML node {other:?}"),
    }
}

fn spec() -> Value {
    let text = std::fs::read_to_string(repo("api/openapi.yaml")).expect("api/openapi.yaml");
    let docs = YamlLoader::load_from_str(&text).expect("the spec is valid YAML");
    to_json(&docs[0])
}

/// The schema validator: errors as `pointer: what`.
struct Validator<'a> {
    spec: &'a Value,
}

impl Validator<'_> {
    fn resolve<'s>(&'s self, schema: &'s Value) -> &'s Value {
        match schema.get("$ref").and_then(Value::as_str) {
            Some(r) => {
                let pointer = r.strip_prefix('#').expect("local $ref");
                let target = self
                    .spec
                    .pointer(pointer)
                    .unwrap_or_else(|| panic!("dangling $ref {r}"));
                self.resolve(target)
            }
            None => schema,
        }
    }

    fn check(&self, schema: &Value, v: &Value, at: &str, errors: &mut Vec<String>) {
        let schema = self.resolve(schema);
        if let Some(types) = schema.get("type") {
            let types: Vec<&str> = match types {
                Value::String(s) => vec![s.as_str()],
                Value::Array(a) => a.iter().filter_map(Value::as_str).collect(),
                _ => vec![],
            };
            let ok = types.iter().any(|t| match *t {
                "object" => v.is_object(),
                "array" => v.is_array(),
                "string" => v.is_string(),
                "boolean" => v.is_boolean(),
                "null" => v.is_null(),
                "number" => v.is_number(),
                "integer" => {
                    v.is_u64() || v.is_i64() || v.as_f64().is_some_and(|f| f.fract() == 0.0)
                }
                other => panic!("unknown type {other} in the spec"),
            });
            if !ok {
                errors.push(format!("{at}: expected {types:?}, got {v}"));
                return;
            }
        }
        if let Some(c) = schema.get("const")
            && c != v
        {
            errors.push(format!("{at}: expected {c}, got {v}"));
        }
        if let Some(Value::Array(options)) = schema.get("enum")
            && !options.contains(v)
        {
            errors.push(format!("{at}: {v} is not one of {options:?}"));
        }
        if let (Some(min), Some(x)) = (schema.get("minimum").and_then(Value::as_f64), v.as_f64())
            && x < min
        {
            errors.push(format!("{at}: {x} < minimum {min}"));
        }
        if let (Some(max), Some(x)) = (schema.get("maximum").and_then(Value::as_f64), v.as_f64())
            && x > max
        {
            errors.push(format!("{at}: {x} > maximum {max}"));
        }
        if let Value::Object(obj) = v {
            if let Some(Value::Array(req)) = schema.get("required") {
                for r in req.iter().filter_map(Value::as_str) {
                    if !obj.contains_key(r) {
                        errors.push(format!("{at}: missing required {r:?}"));
                    }
                }
            }
            let props = schema.get("properties").and_then(Value::as_object);
            for (k, val) in obj {
                let sub = format!("{at}/{k}");
                match (
                    props.and_then(|p| p.get(k)),
                    schema.get("additionalProperties"),
                ) {
                    (Some(s), _) => self.check(s, val, &sub, errors),
                    (None, Some(Value::Bool(false))) => {
                        errors.push(format!("{at}: unexpected property {k:?}"))
                    }
                    (None, Some(s @ Value::Object(_))) => self.check(s, val, &sub, errors),
                    _ => {}
                }
            }
        }
        if let Value::Array(items) = v {
            if let Some(n) = schema.get("minItems").and_then(Value::as_u64)
                && (items.len() as u64) < n
            {
                errors.push(format!("{at}: {} items < minItems {n}", items.len()));
            }
            if let Some(n) = schema.get("maxItems").and_then(Value::as_u64)
                && (items.len() as u64) > n
            {
                errors.push(format!("{at}: {} items > maxItems {n}", items.len()));
            }
            if let Some(s) = schema.get("items") {
                for (i, item) in items.iter().enumerate() {
                    self.check(s, item, &format!("{at}/{i}"), errors);
                }
            }
        }
        if let Some(Value::Array(options)) = schema.get("oneOf") {
            let passing = options
                .iter()
                .filter(|o| {
                    let mut e = Vec::new();
                    self.check(o, v, at, &mut e);
                    e.is_empty()
                })
                .count();
            if passing != 1 {
                errors.push(format!(
                    "{at}: matches {passing} of the oneOf options, not exactly 1"
                ));
            }
        }
    }

    fn errors(&self, schema: &Value, v: &Value) -> Vec<String> {
        let mut e = Vec::new();
        self.check(schema, v, "", &mut e);
        e
    }
}

/// Checks one real response against the spec's operation; returns the operation's key.
fn conforms(spec: &Value, method: &str, path: &str, r: &Resp) -> (String, String) {
    let op = spec["paths"][path][method].clone();
    assert!(op.is_object(), "{method} {path} is not in the spec");
    let status = r.status.to_string();
    let documented = &op["responses"][&status];
    assert!(
        documented.is_object(),
        "{method} {path} answered {status}, which the spec does not list: {}",
        String::from_utf8_lossy(&r.body)
    );
    let v = Validator { spec };
    let documented = v.resolve(documented).clone();
    if let Some(content) = documented.get("content").and_then(Value::as_object) {
        let ctype = r
            .header("content-type")
            .unwrap_or("")
            .split(';')
            .next()
            .unwrap_or("")
            .trim()
            .to_string();
        let media = content.get(&ctype).unwrap_or_else(|| {
            panic!("{method} {path} {status}: content type {ctype:?} is not in the spec")
        });
        if ctype == "application/json" {
            let body: Value = serde_json::from_slice(&r.body).expect("a JSON body");
            let errors = v.errors(&media["schema"], &body);
            assert!(errors.is_empty(), "{method} {path} {status}: {errors:#?}");
        } else if ctype.starts_with("image/") {
            assert!(
                image::load_from_memory(&r.body).is_ok(),
                "{method} {path}: not an image"
            );
        }
    }
    if let Some(headers) = documented.get("headers").and_then(Value::as_object) {
        for name in headers.keys() {
            assert!(
                r.header(&name.to_ascii_lowercase()).is_some(),
                "{method} {path} {status}: header {name} is documented but missing"
            );
        }
    }
    (method.to_string(), path.to_string())
}

fn scene(name: &str) -> Vec<u8> {
    std::fs::read(support::held_out_scene(5).join(name)).unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_route_answers_as_the_spec_says() {
    let spec = spec();
    let server = start(ServerConfig {
        token: Some("t0ken".into()),
        ..ServerConfig::default()
    })
    .await;
    let a = server.addr;
    let auth = ("Authorization", "Bearer t0ken");
    let json = ("Content-Type", "application/json");
    let png = ("Content-Type", "image/png");
    let frame = scene("frame0.png");
    let (f1, meta) = (scene("frame1.png"), scene("meta.json"));
    let seed = support::SEED_SCENARIO.as_bytes().to_vec();
    let mut covered = BTreeSet::new();
    let mut check = |m: &str, p: &str, r: Resp| {
        covered.insert(conforms(&spec, m, p, &r));
    };

    check(
        "get",
        "/healthz",
        request(a, "GET", "/healthz", &[], b"").await,
    );
    check(
        "get",
        "/readyz",
        request(a, "GET", "/readyz", &[], b"").await,
    );
    check(
        "get",
        "/metrics",
        request(a, "GET", "/metrics", &[], b"").await,
    );
    check(
        "get",
        "/v1/status",
        request(a, "GET", "/v1/status", &[auth], b"").await,
    );
    check(
        "get",
        "/v1/status",
        request(a, "GET", "/v1/status", &[], b"").await,
    );
    check(
        "get",
        "/v1/models",
        request(a, "GET", "/v1/models", &[auth], b"").await,
    );
    // Embedded models cannot be broken, so a reload succeeds.
    check(
        "post",
        "/v1/models/reload",
        request(a, "POST", "/v1/models/reload", &[auth], b"").await,
    );
    for (q, headers) in [
        ("", vec![auth, png]),
        ("", vec![auth, png, ("Accept", "image/png")]),
        ("?overlay=1", vec![auth, png]),
        ("", vec![auth, ("Content-Type", "text/plain")]),
        ("", vec![auth, png]),
    ] {
        let body: &[u8] = if headers.contains(&("Content-Type", "text/plain")) {
            b"x"
        } else {
            &frame
        };
        let r = request(a, "POST", &format!("/v1/segment{q}"), &headers, body).await;
        check("post", "/v1/segment", r);
    }
    check(
        "post",
        "/v1/segment",
        request(a, "POST", "/v1/segment", &[auth, png], &frame[..1000]).await,
    );
    let (ctype, body) = multipart(&[("frame0", &frame), ("frame1", &f1), ("meta", &meta)]);
    let ct = ("Content-Type", ctype.as_str());
    check(
        "post",
        "/v1/depth",
        request(a, "POST", "/v1/depth", &[auth, ct], &body).await,
    );
    check(
        "post",
        "/v1/depth",
        request(
            a,
            "POST",
            "/v1/depth",
            &[auth, ct, ("Accept", "image/png")],
            &body,
        )
        .await,
    );
    // The pair form of /v1/segment: the answer with its plane cue, and a refusal.
    let motion: &[u8] = br#"{"forward_m": 0.05, "left_m": 0, "yaw_rad": 0}"#;
    for parts in [
        vec![
            ("frame", &f1[..]),
            ("previous", &frame[..]),
            ("motion", motion),
        ],
        vec![("frame", &f1[..])],
    ] {
        let (ctype, body) = multipart(&parts);
        let ct = ("Content-Type", ctype.as_str());
        let r = request(a, "POST", "/v1/segment", &[auth, ct], &body).await;
        check("post", "/v1/segment", r);
    }
    let (ctype, body) = multipart(&[("frame0", &frame)]);
    check(
        "post",
        "/v1/depth",
        request(
            a,
            "POST",
            "/v1/depth",
            &[auth, ("Content-Type", &ctype)],
            &body,
        )
        .await,
    );
    check(
        "post",
        "/v1/plan",
        request(a, "POST", "/v1/plan", &[auth, json], &seed).await,
    );
    check(
        "post",
        "/v1/plan",
        request(a, "POST", "/v1/plan", &[auth, json], b"{").await,
    );
    let bad = String::from_utf8(seed.clone())
        .unwrap()
        .replace("[] !obs", "[] !");
    check(
        "post",
        "/v1/plan",
        request(a, "POST", "/v1/plan", &[auth, json], bad.as_bytes()).await,
    );
    // A plain GET of the stream route is not an upgrade.
    check(
        "get",
        "/v1/stream",
        request(a, "GET", "/v1/stream", &[auth], b"").await,
    );
    check(
        "get",
        "/v1/stream",
        request(a, "GET", "/v1/stream", &[], b"").await,
    );

    // A real session: the upgrade, then the messages against their schemas.
    let mut req = tokio_tungstenite::tungstenite::client::IntoClientRequest::into_client_request(
        format!("ws://{a}/v1/stream"),
    )
    .unwrap();
    req.headers_mut()
        .insert("authorization", "Bearer t0ken".parse().unwrap());
    let (mut ws, resp) = tokio_tungstenite::connect_async(req)
        .await
        .expect("upgrade");
    assert_eq!(resp.status().as_u16(), 101);
    assert!(spec["paths"]["/v1/stream"]["get"]["responses"]["101"].is_object());
    let v = Validator { spec: &spec };
    let hello = serde_json::json!({
        "type": "hello", "protocol": 1, "car_id": "openapi",
        "camera": {"width": 640, "height": 480, "fx": 532.5694, "fy": 532.5694, "cx": 319.5, "cy": 239.5,
                   "height_m": 0.1287, "pitch_rad": 0.119, "max_pan_rad": 0.8},
        "mission": {"formula": "<> g1", "regions": {"g1": {"min_x_m": 1.0, "min_y_m": 1.0, "max_x_m": 1.4, "max_y_m": 1.4}},
                    "area": {"min_x_m": 0.0, "min_y_m": 0.0, "max_x_m": 4.0, "max_y_m": 4.0}}
    });
    let schema = |name: &str| spec["components"]["schemas"][name].clone();
    assert!(
        v.errors(&schema("StreamHello"), &hello).is_empty(),
        "the example hello conforms"
    );
    ws.send(Message::Text(hello.to_string().into()))
        .await
        .unwrap();
    let ready: Value = match ws.next().await.expect("a reply").expect("no error") {
        Message::Text(t) => serde_json::from_str(t.as_str()).unwrap(),
        other => panic!("expected text, got {other:?}"),
    };
    assert_eq!(ready["type"], "ready", "{ready}");
    let e = v.errors(&schema("StreamServerMessage"), &ready);
    assert!(e.is_empty(), "ready: {e:#?}");
    let header = groundnav_protocol::FrameHeader {
        seq: 1,
        pose: groundnav_protocol::Pose {
            x_m: 0.5,
            y_m: 0.5,
            yaw_rad: 0.0,
        },
        captured_ms: Some(7),
        camera_pan_rad: Some(0.3),
        pose_source: None,
    };
    assert!(
        v.errors(
            &schema("FrameHeader"),
            &serde_json::to_value(header).unwrap()
        )
        .is_empty()
    );
    ws.send(Message::Binary(
        groundnav_protocol::encode_frame(&header, &frame).into(),
    ))
    .await
    .unwrap();
    let command: Value = loop {
        match ws.next().await.expect("a reply").expect("no error") {
            Message::Text(t) => break serde_json::from_str(t.as_str()).unwrap(),
            Message::Ping(_) | Message::Pong(_) => continue,
            other => panic!("expected text, got {other:?}"),
        }
    };
    assert_eq!(command["type"], "command", "{command}");
    assert_eq!(command["seq"], 1);
    let pan = command["camera_pan_rad"]
        .as_f64()
        .expect("a pan for a pan servo");
    assert!(pan.abs() <= 0.8, "{command}");
    let e = v.errors(&schema("StreamServerMessage"), &command);
    assert!(e.is_empty(), "command: {e:#?}");

    // The page, its files, the sessions, and an observer of the session above.
    check("get", "/", request(a, "GET", "/", &[], b"").await);
    for file in ["app.js", "style.css", "segment.html", "nope.js"] {
        let r = request(a, "GET", &format!("/ui/{file}"), &[], b"").await;
        check("get", "/ui/{file}", r);
    }
    let sessions = request(a, "GET", "/v1/sessions", &[auth], b"").await;
    let id = sessions.json()["sessions"][0]["session"]
        .as_str()
        .expect("the session is listed")
        .to_string();
    check("get", "/v1/sessions", sessions);
    check(
        "get",
        "/v1/sessions",
        request(a, "GET", "/v1/sessions", &[], b"").await,
    );
    let observe = format!("/v1/observe/{id}");
    let upgrade = [
        ("Connection", "Upgrade"),
        ("Upgrade", "websocket"),
        ("Sec-WebSocket-Version", "13"),
        ("Sec-WebSocket-Key", "dGhlIHNhbXBsZSBub25jZQ=="),
    ];
    let wrong = [&upgrade[..], &[("Authorization", "Bearer nope")]].concat();
    for (path, headers) in [
        ("/v1/observe/nope", &upgrade[..]),
        (observe.as_str(), &[auth][..]),
        (observe.as_str(), &wrong[..]),
    ] {
        check(
            "get",
            "/v1/observe/{session}",
            request(a, "GET", path, headers, b"").await,
        );
    }
    let mut req = tokio_tungstenite::tungstenite::client::IntoClientRequest::into_client_request(
        format!("ws://{a}{observe}"),
    )
    .unwrap();
    req.headers_mut()
        .insert("authorization", "Bearer t0ken".parse().unwrap());
    let (mut obs, resp) = tokio_tungstenite::connect_async(req)
        .await
        .expect("observer upgrade");
    assert_eq!(resp.status().as_u16(), 101);
    assert!(spec["paths"]["/v1/observe/{session}"]["get"]["responses"]["101"].is_object());
    let mut next_text = async || -> Value {
        loop {
            match obs.next().await.expect("a message").expect("no error") {
                Message::Text(t) => break serde_json::from_str(t.as_str()).unwrap(),
                Message::Ping(_) | Message::Pong(_) => continue,
                other => panic!("expected text, got {other:?}"),
            }
        }
    };
    let first = next_text().await;
    let e = v.errors(&schema("ObserveSession"), &first);
    assert!(e.is_empty(), "session: {e:#?} {first}");
    let header = groundnav_protocol::FrameHeader { seq: 2, ..header };
    ws.send(Message::Binary(
        groundnav_protocol::encode_frame(&header, &frame).into(),
    ))
    .await
    .unwrap();
    let observation = next_text().await;
    assert_eq!(observation["seq"], 2);
    let e = v.errors(&schema("ObserveObservation"), &observation);
    assert!(e.is_empty(), "observation: {e:#?}");
    let _ = ws.close(None).await;

    // Every operation of the spec was exercised.
    let mut in_spec = BTreeSet::new();
    for (path, ops) in spec["paths"].as_object().unwrap() {
        for method in ops.as_object().unwrap().keys() {
            in_spec.insert((method.clone(), path.clone()));
        }
    }
    assert_eq!(covered, in_spec);
    server.stop().await;
}

#[test]
fn the_validator_finds_what_is_wrong() {
    let spec = spec();
    let v = Validator { spec: &spec };
    let error = serde_json::json!({"error": {"code": "x", "message": "y"}});
    assert!(
        v.errors(
            &serde_json::json!({"$ref": "#/components/schemas/Error"}),
            &error
        )
        .is_empty()
    );
    let extra = serde_json::json!({"error": {"code": "x", "message": "y", "more": 1}});
    assert_eq!(
        v.errors(
            &serde_json::json!({"$ref": "#/components/schemas/Error"}),
            &extra
        )
        .len(),
        1
    );
    let missing = serde_json::json!({"error": {"code": "x"}});
    assert!(
        v.errors(
            &serde_json::json!({"$ref": "#/components/schemas/Error"}),
            &missing
        )[0]
        .contains("message")
    );
    let s = serde_json::json!({"type": "array", "items": {"type": "integer"}, "maxItems": 2});
    assert_eq!(v.errors(&s, &serde_json::json!([1, 2])).len(), 0);
    assert_eq!(v.errors(&s, &serde_json::json!([1, 2.5])).len(), 1);
    assert_eq!(v.errors(&s, &serde_json::json!([1, 2, 3])).len(), 1);
    let one = serde_json::json!({"oneOf": [{"type": "string"}, {"type": "integer"}]});
    assert!(v.errors(&one, &serde_json::json!(3)).is_empty());
    assert_eq!(v.errors(&one, &serde_json::json!(true)).len(), 1);
    let nullable = serde_json::json!({"type": ["number", "null"], "minimum": 0});
    assert!(v.errors(&nullable, &Value::Null).is_empty());
    assert_eq!(v.errors(&nullable, &serde_json::json!(-1)).len(), 1);
}
