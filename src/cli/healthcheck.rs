//! `groundnav healthcheck`: one HTTP GET for container health checks, so the image needs no
//! curl. Exit 0 on a 200, else 1 with a one-line reason (Docker's HEALTHCHECK reserves 2).

use super::http::{Connection, Prepared, Target};
use clap::Args;
use std::process::ExitCode;
use std::time::Duration;

/// Flags of `groundnav healthcheck`.
#[derive(Debug, Args)]
#[command(
    after_long_help = "Sends one plain HTTP/1.1 GET and exits 0 if the answer is 200, else 1 with a one-line \
reason on stderr (connection refused, timeout, another status). Made for the container's HEALTHCHECK \
and for scripts: the runtime image has no curl.\n\nExample: groundnav healthcheck --url http://127.0.0.1:8080/readyz"
)]
pub struct HealthcheckArgs {
    /// URL to GET (plain http://).
    #[arg(long, default_value = "http://127.0.0.1:8080/healthz")]
    pub url: String,
    /// Time allowed for connecting, sending and reading the whole answer, milliseconds.
    #[arg(long, default_value_t = 2000)]
    pub timeout_ms: u64,
}

/// Runs the check: exit 0 when the URL answers 200, else 1.
pub fn run(args: HealthcheckArgs) -> anyhow::Result<ExitCode> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let timeout = Duration::from_millis(args.timeout_ms.max(1));
    let outcome = runtime.block_on(async {
        match tokio::time::timeout(timeout, check(&args.url)).await {
            Ok(result) => result,
            Err(_) => Err(format!("no answer within {} ms", args.timeout_ms)),
        }
    });
    match outcome {
        Ok(status) => {
            println!("healthy: {status} from {}", args.url);
            Ok(ExitCode::SUCCESS)
        }
        Err(reason) => {
            eprintln!("unhealthy: {}: {reason}", args.url);
            Ok(ExitCode::from(1))
        }
    }
}

/// GETs `url`; Ok with the status line's code and reason on a 200, else why not.
async fn check(url: &str) -> Result<String, String> {
    let target = Target::parse(url).map_err(|e| e.to_string())?;
    let addrs = target.resolve().await.map_err(|e| e.to_string())?;
    let mut conn = Connection::connect(&addrs)
        .await
        .map_err(|e| e.to_string())?;
    let request = Prepared {
        method: hyper::Method::GET,
        target,
        headers: vec![
            ("Accept".into(), "*/*".into()),
            ("Connection".into(), "close".into()),
        ],
        body: bytes::Bytes::new(),
    };
    let resp = conn.send(&request).await.map_err(|e| e.to_string())?;
    let status = format!("{} {}", resp.status, resp.reason);
    if resp.status == 200 {
        Ok(status)
    } else {
        let body: String = String::from_utf8_lossy(&resp.body)
            .chars()
            .map(|c| if c.is_control() { ' ' } else { c })
            .collect();
        Err(format!("{status}: {}", body.trim()))
    }
}
