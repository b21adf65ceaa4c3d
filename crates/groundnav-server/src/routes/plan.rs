//! `POST /v1/plan`: an LTL mission over named regions of a map, planned and tracked.
//!
//! The body is a scenario in the JSON form of `crates/groundnav-plan/tests/data/seed-map.json` (grid or map,
//! regions, formula, start, kinematics), either alone or wrapped as
//! `{"scenario": {...}, "map": <occupancy grid JSON>, "cycles": 1, "vehicle": "turn" | "bicycle"}`.
//! Region masks given as file paths are refused: the server reads no files named by clients.
//!
//! # Cost admission
//!
//! The request's cost is checked before anything proportional to it is allocated: the grid (of
//! `grid` or of `map`) may hold at most [`MAX_PLAN_CELLS`] cells, read from the JSON's sizes
//! before the grid is built; then, on the CPU pool, the formula is translated and the product
//! of the automaton's states and the grid's cells may be at most [`MAX_PLAN_PRODUCT_NODES`].
//! Either limit answers 422 `too_large`, naming the limit and the value. Everything
//! proportional to the request runs on the CPU pool, under the request's deadline: the JSON
//! parse of the body, the map, the world, the translation, the search and the answer's JSON.

use crate::error::ApiError;
use crate::routes::body::{Body, json_bytes, parse_json};
use crate::routes::encode::json_response;
use crate::{AppState, RequestDeadline};
use axum::extract::State;
use axum::http::HeaderMap;
use axum::response::{IntoResponse, Response};
use groundnav_core::grid::OccupancyGrid;
use groundnav_plan::control::Vehicle;
use groundnav_plan::mission::{Mission, MissionError};
use groundnav_plan::report::{RunError, RunParams, StageTimings, run_scenario};
use groundnav_plan::search::{Planner, SearchError};
use groundnav_plan::world::{Scenario, ScenarioSpec};
use serde::Deserialize;
use serde_json::{Value, json};

/// Most grid cells a plan may have (1000 x 1000, the size of the planner's benchmark).
pub const MAX_PLAN_CELLS: usize = 1_000_000;

/// Most nodes of the planner's product graph (grid cells times automaton states) a plan may
/// have: an automaton of 16 states over the largest grid.
pub const MAX_PLAN_PRODUCT_NODES: usize = 16_000_000;

/// The grid's size declared by the request (its `map`, else the scenario's `grid`), checked
/// against [`MAX_PLAN_CELLS`] before any grid is built.
fn check_cells(request: &PlanRequest) -> Result<usize, ApiError> {
    let size = |v: &Value, key: &str| v.get(key).and_then(Value::as_u64);
    let (what, w, h) = match (&request.map, &request.scenario.grid) {
        (Some(map), _) => match (size(map, "width"), size(map, "height")) {
            (Some(w), Some(h)) => ("map", w, h),
            _ => return Ok(0), // the map's own check names what is missing
        },
        (None, Some(g)) => ("grid", g.width as u64, g.height as u64),
        (None, None) => return Ok(0),
    };
    let cells = w.saturating_mul(h);
    if cells > MAX_PLAN_CELLS as u64 {
        return Err(ApiError::unprocessable(
            "too_large",
            format!(
                "{what}: {w} x {h} = {cells} cells is more than the limit of {MAX_PLAN_CELLS} cells"
            ),
        ));
    }
    Ok(cells as usize)
}

/// The wrapped form of the request.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlanRequest {
    scenario: ScenarioSpec,
    #[serde(default)]
    map: Option<Value>,
    #[serde(default = "one")]
    cycles: usize,
    #[serde(default)]
    vehicle: Option<String>,
}

fn one() -> usize {
    1
}

fn parse_request(value: Value) -> Result<PlanRequest, ApiError> {
    let wrapped = value.get("scenario").is_some();
    let request = if wrapped {
        serde_json::from_value::<PlanRequest>(value)
    } else {
        serde_json::from_value::<ScenarioSpec>(value).map(|scenario| PlanRequest {
            scenario,
            map: None,
            cycles: 1,
            vehicle: None,
        })
    }
    .map_err(|e| {
        ApiError::unprocessable("invalid_scenario", format!("the scenario is invalid: {e}"))
    })?;
    if let Some((name, _)) = request
        .scenario
        .regions
        .iter()
        .find(|(_, r)| r.mask.is_some())
    {
        return Err(ApiError::unprocessable(
            "invalid_scenario",
            format!(
                "regions.{name}.mask: region masks by file path are not accepted over HTTP; give rect, polygon or cells"
            ),
        ));
    }
    if !(1..=20).contains(&request.cycles) {
        return Err(ApiError::unprocessable(
            "invalid_scenario",
            format!("cycles: must be 1 to 20, got {}", request.cycles),
        ));
    }
    Ok(request)
}

fn mission_error(e: RunError) -> ApiError {
    let code = match &e {
        RunError::Mission(MissionError::Parse(_)) => "invalid_formula",
        RunError::Mission(MissionError::Unsatisfiable { .. }) => "unsatisfiable_mission",
        RunError::Mission(MissionError::UnknownRegion { .. }) => "unknown_region",
        RunError::Mission(MissionError::UnreachableRegion { .. }) => "unreachable_region",
        _ => "plan_failed",
    };
    ApiError::unprocessable(code, e.to_string())
}

/// The CPU work of a plan: the map, the world, the translation and its product check, the
/// search and the tracking.
fn run_request(
    request: PlanRequest,
    vehicle: Option<Vehicle>,
    deadline: &RequestDeadline,
) -> Result<groundnav_plan::report::ScenarioRun, ApiError> {
    let map = match &request.map {
        Some(v) => Some(
            OccupancyGrid::from_json(&v.to_string())
                .map_err(|e| ApiError::unprocessable("invalid_map", format!("map: {e}")))?,
        ),
        None => None,
    };
    let scenario = Scenario::from_spec(&request.scenario, map.as_ref(), None)
        .map_err(|e| ApiError::unprocessable("invalid_scenario", e.to_string()))?;
    let mission = Mission::parse(&scenario.formula).map_err(|e| mission_error(e.into()))?;
    let cells = scenario.world.width() * scenario.world.height();
    let states = mission.automaton.states.len();
    let nodes = cells.saturating_mul(states);
    if nodes > MAX_PLAN_PRODUCT_NODES {
        return Err(ApiError::unprocessable(
            "too_large",
            format!(
                "{states} automaton states over {cells} cells = {nodes} product nodes is more than the limit of {MAX_PLAN_PRODUCT_NODES}"
            ),
        ));
    }
    let options = RunParams {
        cycles: request.cycles,
        vehicle,
        ..RunParams::default()
    };
    let mut planner = Planner::new();
    planner.set_deadline(deadline.at);
    run_scenario(&scenario, &options, &mut planner).map_err(|e| match e {
        RunError::Mission(MissionError::Search(SearchError::DeadlinePassed { .. })) => {
            deadline.stopped()
        }
        e => mission_error(e),
    })
}

/// `POST /v1/plan`.
pub async fn plan(State(state): State<AppState>, headers: HeaderMap, body: Body) -> Response {
    let result = async {
        let bytes = json_bytes(&headers, body)?;
        let metrics = state.metrics.clone();
        let deadline = state.request_deadline();
        let (resp, timings) = state
            .pool
            .run(&state.metrics, move || plan_job(&bytes, &deadline))
            .await??;
        metrics.record_stage("plan_translate", timings.translate_ms / 1e3);
        metrics.record_stage("plan_search", timings.search_ms / 1e3);
        metrics.record_stage("plan_track", timings.track_ms / 1e3);
        Ok::<_, ApiError>(resp)
    }
    .await;
    match result {
        Ok(resp) => resp,
        Err(e) => e.into_response(),
    }
}

/// The whole of a plan request on the pool: the parse, the cost admission, the plan and the
/// answer's JSON.
fn plan_job(
    bytes: &[u8],
    deadline: &RequestDeadline,
) -> Result<(Response, StageTimings), ApiError> {
    let request = parse_request(parse_json(bytes)?)?;
    check_cells(&request)?;
    let vehicle = match request.vehicle.as_deref() {
        None => None,
        Some("turn") => Some(Vehicle::report_turn_model()),
        Some("bicycle") => Some(Vehicle::real_car()),
        Some(other) => {
            return Err(ApiError::unprocessable(
                "invalid_scenario",
                format!("vehicle: {other:?} is not \"turn\" or \"bicycle\""),
            ));
        }
    };
    let run = run_request(request, vehicle, deadline)?;
    let cells = |steps: &[groundnav_plan::search::PlanStep]| {
        steps.iter().map(|s| [s.col, s.row]).collect::<Vec<_>>()
    };
    let resp = json_response(&json!({
        "report": run.report,
        "path": {"prefix": cells(&run.plan.prefix), "cycle": cells(&run.plan.cycle)},
        "controls": run.trajectory.controls,
        "trajectory": run.trajectory.samples,
        "automaton": run.mission.automaton.to_json_value(),
    }))?;
    Ok((resp, run.report.timings))
}
