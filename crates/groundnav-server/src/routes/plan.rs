//! `POST /v1/plan`: an LTL mission over named regions of a map, planned and tracked.
//!
//! The body is a scenario in the JSON form of `../shared/scenarios/seed-map.json` (grid or map,
//! regions, formula, start, kinematics), either alone or wrapped as
//! `{"scenario": {...}, "map": <occupancy grid JSON>, "cycles": 1, "vehicle": "turn" | "bicycle"}`.
//! Region masks given as file paths are refused: the server reads no files named by clients.

use crate::AppState;
use crate::error::ApiError;
use crate::routes::body::{Body, json_body};
use axum::Json;
use axum::extract::State;
use axum::http::HeaderMap;
use axum::response::{IntoResponse, Response};
use groundnav_core::grid::OccupancyGrid;
use groundnav_plan::control::Vehicle;
use groundnav_plan::mission::MissionError;
use groundnav_plan::report::{RunError, RunParams, run_scenario};
use groundnav_plan::search::Planner;
use groundnav_plan::world::{Scenario, ScenarioSpec};
use serde::Deserialize;
use serde_json::{Value, json};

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

/// `POST /v1/plan`.
pub async fn plan(State(state): State<AppState>, headers: HeaderMap, body: Body) -> Response {
    let result = async {
        let request = parse_request(json_body(&headers, body)?)?;
        let map = match &request.map {
            Some(v) => Some(
                OccupancyGrid::from_json(&v.to_string())
                    .map_err(|e| ApiError::unprocessable("invalid_map", format!("map: {e}")))?,
            ),
            None => None,
        };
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
        let scenario = Scenario::from_spec(&request.scenario, map.as_ref(), None)
            .map_err(|e| ApiError::unprocessable("invalid_scenario", e.to_string()))?;
        let options = RunParams {
            cycles: request.cycles,
            vehicle,
            ..RunParams::default()
        };
        let metrics = state.metrics.clone();
        let run = state
            .pool
            .run(&state.metrics, move || {
                run_scenario(&scenario, &options, &mut Planner::new())
            })
            .await?
            .map_err(mission_error)?;
        metrics.record_stage("plan_translate", run.report.timings.translate_ms / 1e3);
        metrics.record_stage("plan_search", run.report.timings.search_ms / 1e3);
        metrics.record_stage("plan_track", run.report.timings.track_ms / 1e3);
        let cells = |steps: &[groundnav_plan::search::PlanStep]| {
            steps.iter().map(|s| [s.col, s.row]).collect::<Vec<_>>()
        };
        Ok(Json(json!({
            "report": run.report,
            "path": {"prefix": cells(&run.plan.prefix), "cycle": cells(&run.plan.cycle)},
            "controls": run.trajectory.controls,
            "trajectory": run.trajectory.samples,
            "automaton": run.mission.automaton.to_json_value(),
        })))
    }
    .await;
    match result {
        Ok(json) => json.into_response(),
        Err(e) => e.into_response(),
    }
}
