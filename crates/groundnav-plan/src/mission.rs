//! A mission: an LTL formula over region names, its automaton, and the diagnosis of missions
//! that cannot be carried out (which part of the formula, which region).

use crate::buchi::{Buchi, TranslateError, translate};
use crate::ltl::nnf::{NnfArena, Node};
use crate::ltl::{Formula, ParseError, parse};
use crate::search::{Plan, Planner, SearchError, grid_moves};
use crate::world::World;
use std::collections::BTreeMap;
use thiserror::Error;

/// Most top-level conjuncts examined when looking for the part of a mission that fails.
pub const MAX_DIAGNOSED_CONJUNCTS: usize = 12;

/// Why a mission cannot be planned.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MissionError {
    /// The formula does not parse.
    #[error("mission formula: {0}")]
    Parse(ParseError),
    /// The formula is too large to translate.
    #[error("mission formula: {0}")]
    Translate(TranslateError),
    /// No infinite run satisfies the formula, on any map.
    #[error("the mission is unsatisfiable: {part} cannot hold")]
    Unsatisfiable {
        /// The smallest failing set of top-level conjuncts, e.g. "`F a` together with `G !a`".
        part: String,
    },
    /// The formula names a region the map does not have.
    #[error("the mission names region `{name}` (column {column}), which the map does not define")]
    UnknownRegion {
        /// The name.
        name: String,
        /// 1-based column of its first occurrence in the formula.
        column: usize,
    },
    /// A region the mission needs has no free cell the car can reach.
    #[error("region `{name}` cannot be reached from the start")]
    UnreachableRegion {
        /// The region.
        name: String,
    },
    /// The search failed for another reason.
    #[error("{0}")]
    Search(SearchError),
    /// Every region is reachable, yet no path satisfies this part of the mission.
    #[error("no path on this map satisfies {part}")]
    Infeasible {
        /// The smallest failing set of top-level conjuncts.
        part: String,
    },
}

// Conversions by hand, not `#[from]`: the inner error is shown in the message, so it must not
// also be reported as the source (error chains would print it twice).
impl From<ParseError> for MissionError {
    fn from(e: ParseError) -> Self {
        MissionError::Parse(e)
    }
}

impl From<TranslateError> for MissionError {
    fn from(e: TranslateError) -> Self {
        MissionError::Translate(e)
    }
}

/// A parsed and translated mission.
#[derive(Debug, Clone)]
pub struct Mission {
    /// The text as given.
    pub text: String,
    /// The formula.
    pub formula: Formula,
    /// First column of each region name in the text.
    pub atom_columns: BTreeMap<String, usize>,
    /// The Büchi automaton of the formula.
    pub automaton: Buchi,
}

fn describe_parts(parts: &[&Formula]) -> String {
    let quoted: Vec<String> = parts.iter().map(|f| format!("`{f}`")).collect();
    match quoted.len() {
        1 => quoted[0].clone(),
        _ => format!("{} together", quoted.join(" and ")),
    }
}

/// The smallest subset (by deletion) of `parts` for which `fails` holds, given that it holds
/// for all of them.
fn minimal_failing<'a>(
    parts: Vec<&'a Formula>,
    mut fails: impl FnMut(&[&'a Formula]) -> bool,
) -> Vec<&'a Formula> {
    let mut keep = parts;
    if keep.len() > MAX_DIAGNOSED_CONJUNCTS {
        return keep;
    }
    let mut i = 0;
    while i < keep.len() && keep.len() > 1 {
        let mut trial = keep.clone();
        trial.remove(i);
        if fails(&trial) {
            keep = trial;
        } else {
            i += 1;
        }
    }
    keep
}

impl Mission {
    /// Parses and translates `text`; an unsatisfiable formula is an error naming the smallest
    /// set of its top-level conjuncts that cannot hold together.
    pub fn parse(text: &str) -> Result<Self, MissionError> {
        let parsed = parse(text)?;
        let automaton = translate(&parsed.formula)?;
        if automaton.is_empty() {
            let parts = parsed.formula.conjuncts();
            let core = minimal_failing(parts, |sub| {
                translate(&Formula::conjunction(sub.iter().copied())).is_ok_and(|b| b.is_empty())
            });
            return Err(MissionError::Unsatisfiable {
                part: describe_parts(&core),
            });
        }
        Ok(Self {
            text: text.to_string(),
            formula: parsed.formula,
            atom_columns: parsed.atom_columns,
            automaton,
        })
    }

    /// Checks that every region the formula names exists in `world`.
    pub fn check_regions(&self, world: &World) -> Result<(), MissionError> {
        for (name, &column) in &self.atom_columns {
            if world.region_index(name).is_none() {
                return Err(MissionError::UnknownRegion {
                    name: name.clone(),
                    column,
                });
            }
        }
        Ok(())
    }

    /// Regions that occur un-negated in the negation normal form (the ones the mission may
    /// need to visit).
    pub fn positive_regions(&self) -> Vec<String> {
        let (arena, _) = NnfArena::from_formula(&self.formula);
        let mut out: Vec<String> = (0..arena.len() as u32)
            .filter_map(|id| match arena.node(id) {
                Node::Lit {
                    prop,
                    positive: true,
                } => Some(arena.propositions()[prop as usize].clone()),
                _ => None,
            })
            .collect();
        out.sort();
        out.dedup();
        out
    }

    /// Plans the mission on `world` from cell `start` (`(col, row)`). A failure is diagnosed: an
    /// unknown region, a needed region with no reachable free cell, or the smallest set of
    /// top-level conjuncts that no path satisfies.
    pub fn plan(
        &self,
        planner: &mut Planner,
        world: &World,
        start: (usize, usize),
    ) -> Result<Plan, MissionError> {
        self.check_regions(world)?;
        match planner.plan(world, &self.automaton, start) {
            Ok(p) => Ok(p),
            Err(SearchError::NoLasso) => Err(self.diagnose(planner, world, start)),
            Err(e) => Err(MissionError::Search(e)),
        }
    }

    fn diagnose(
        &self,
        planner: &mut Planner,
        world: &World,
        start: (usize, usize),
    ) -> MissionError {
        let reach = reachable_cells(world, start);
        for name in self.positive_regions() {
            let Some(k) = world.region_index(&name) else {
                continue;
            };
            let any = world
                .region_masks()
                .iter()
                .zip(&reach)
                .any(|(&m, &r)| r && m >> k & 1 == 1);
            if !any {
                return MissionError::UnreachableRegion { name };
            }
        }
        let parts = self.formula.conjuncts();
        let core = minimal_failing(parts, |sub| {
            let f = Formula::conjunction(sub.iter().copied());
            match translate(&f) {
                Ok(b) => matches!(planner.plan(world, &b, start), Err(SearchError::NoLasso)),
                Err(_) => false,
            }
        });
        MissionError::Infeasible {
            part: describe_parts(&core),
        }
    }
}

/// Free cells reachable from `start` by the planner's moves (8-connected, no corner cutting).
pub fn reachable_cells(world: &World, start: (usize, usize)) -> Vec<bool> {
    let (w, h) = (world.width(), world.height());
    let blocked = world.blocked();
    let mut seen = vec![false; w * h];
    let s = world.index(start.0.min(w - 1), start.1.min(h - 1));
    if blocked[s] {
        return seen;
    }
    seen[s] = true;
    let mut stack = vec![s];
    while let Some(c) = stack.pop() {
        grid_moves(w, h, blocked, c, |n, _| {
            if !seen[n] {
                seen[n] = true;
                stack.push(n);
            }
        });
    }
    seen
}
