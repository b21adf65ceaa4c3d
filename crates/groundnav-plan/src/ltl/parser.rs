//! A recursive-descent parser with the operator precedence of Spot and ltl2ba.
//!
//! From loosest to tightest binding:
//!
//! | level | operators | associativity |
//! |---|---|---|
//! | 1 | `->`, `<->` | right |
//! | 2 | `\|\|` | left |
//! | 3 | `&&` | left |
//! | 4 | `U`, `R`, `W` | right |
//! | 5 | `!`, `X`/`N`, `F`/`<>`, `G`/`[]` (prefix) | — |
//!
//! So `[]<> s && <> g1` is `(G F s) && (F g1)`, `! a U b` is `(!a) U b`, `a U b U c` is
//! `a U (b U c)` and `a -> b -> c` is `a -> (b -> c)`.

use super::ast::Formula;
use super::lexer::{LexError, Token, TokenKind, tokenize};
use std::collections::BTreeMap;
use thiserror::Error;

/// Deepest nesting accepted (parentheses and unary operators), so hostile input cannot overflow
/// the stack.
pub const MAX_NESTING: usize = 500;

/// Why a formula does not parse. Every variant carries the 1-based column of the problem.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum ParseError {
    /// A character that starts no token.
    #[error(transparent)]
    Lex(#[from] LexError),
    /// A token where something else was expected.
    #[error("expected {expected} at column {column}, found `{found}`")]
    Unexpected {
        /// 1-based column of the token.
        column: usize,
        /// The token as written.
        found: String,
        /// What would have been valid.
        expected: &'static str,
    },
    /// The text ended too early.
    #[error("expected {expected} at column {column}, found the end of the formula")]
    UnexpectedEnd {
        /// 1-based column just past the last character.
        column: usize,
        /// What would have been valid.
        expected: &'static str,
    },
    /// A `(` without its `)`.
    #[error("the parenthesis opened at column {column} is never closed")]
    Unclosed {
        /// 1-based column of the `(`.
        column: usize,
    },
    /// Nesting deeper than `MAX_NESTING` (500).
    #[error("formula nested more than {MAX_NESTING} levels deep at column {column}")]
    TooDeep {
        /// 1-based column where the limit was passed.
        column: usize,
    },
}

impl ParseError {
    /// The 1-based column the error points at.
    pub fn column(&self) -> usize {
        match self {
            ParseError::Lex(e) => e.column,
            ParseError::Unexpected { column, .. }
            | ParseError::UnexpectedEnd { column, .. }
            | ParseError::Unclosed { column }
            | ParseError::TooDeep { column } => *column,
        }
    }
}

/// A parsed formula and where each atomic proposition first appears.
#[derive(Debug, Clone, PartialEq)]
pub struct ParsedFormula {
    /// The tree.
    pub formula: Formula,
    /// Each atom's first 1-based column in the text (to point at an unknown region).
    pub atom_columns: BTreeMap<String, usize>,
}

/// Parses `text` (see the module documentation for the syntax).
pub fn parse(text: &str) -> Result<ParsedFormula, ParseError> {
    let tokens = tokenize(text)?;
    let mut p = Parser {
        tokens: &tokens,
        pos: 0,
        end_column: text.chars().count() + 1,
        depth: 0,
        atom_columns: BTreeMap::new(),
    };
    let formula = p.implication()?;
    if let Some(t) = p.peek() {
        return Err(ParseError::Unexpected {
            column: t.column,
            found: describe(&t.kind),
            expected: "an operator or the end of the formula",
        });
    }
    Ok(ParsedFormula {
        formula,
        atom_columns: p.atom_columns,
    })
}

fn describe(kind: &TokenKind) -> String {
    match kind {
        TokenKind::Ident(s) => s.clone(),
        TokenKind::True => "true".into(),
        TokenKind::False => "false".into(),
        TokenKind::Not => "!".into(),
        TokenKind::Next => "X".into(),
        TokenKind::Globally => "G".into(),
        TokenKind::Finally => "F".into(),
        TokenKind::Until => "U".into(),
        TokenKind::Release => "R".into(),
        TokenKind::WeakUntil => "W".into(),
        TokenKind::And => "&&".into(),
        TokenKind::Or => "||".into(),
        TokenKind::Implies => "->".into(),
        TokenKind::Iff => "<->".into(),
        TokenKind::LParen => "(".into(),
        TokenKind::RParen => ")".into(),
    }
}

struct Parser<'a> {
    tokens: &'a [Token],
    pos: usize,
    end_column: usize,
    depth: usize,
    atom_columns: BTreeMap<String, usize>,
}

/// A constructor of a binary formula node.
type BinaryMaker = fn(Box<Formula>, Box<Formula>) -> Formula;

const OPERAND: &str = "a proposition, `true`, `false`, a unary operator or `(`";

impl Parser<'_> {
    fn peek(&self) -> Option<&Token> {
        self.tokens.get(self.pos)
    }

    fn column(&self) -> usize {
        self.peek().map_or(self.end_column, |t| t.column)
    }

    fn enter(&mut self) -> Result<(), ParseError> {
        self.depth += 1;
        if self.depth > MAX_NESTING {
            return Err(ParseError::TooDeep {
                column: self.column(),
            });
        }
        Ok(())
    }

    /// Level 1: `a -> b`, `a <-> b`, right-associative.
    fn implication(&mut self) -> Result<Formula, ParseError> {
        self.enter()?;
        let lhs = self.disjunction()?;
        let out = match self.peek().map(|t| &t.kind) {
            Some(TokenKind::Implies) => {
                self.pos += 1;
                Formula::Implies(Box::new(lhs), Box::new(self.implication()?))
            }
            Some(TokenKind::Iff) => {
                self.pos += 1;
                Formula::Iff(Box::new(lhs), Box::new(self.implication()?))
            }
            _ => lhs,
        };
        self.depth -= 1;
        Ok(out)
    }

    /// Level 2: `a || b`, left-associative.
    fn disjunction(&mut self) -> Result<Formula, ParseError> {
        let mut lhs = self.conjunction()?;
        while matches!(self.peek().map(|t| &t.kind), Some(TokenKind::Or)) {
            self.pos += 1;
            lhs = Formula::Or(Box::new(lhs), Box::new(self.conjunction()?));
        }
        Ok(lhs)
    }

    /// Level 3: `a && b`, left-associative.
    fn conjunction(&mut self) -> Result<Formula, ParseError> {
        let mut lhs = self.binary_temporal()?;
        while matches!(self.peek().map(|t| &t.kind), Some(TokenKind::And)) {
            self.pos += 1;
            lhs = Formula::And(Box::new(lhs), Box::new(self.binary_temporal()?));
        }
        Ok(lhs)
    }

    /// Level 4: `a U b`, `a R b`, `a W b`, right-associative.
    fn binary_temporal(&mut self) -> Result<Formula, ParseError> {
        self.enter()?;
        let lhs = self.unary()?;
        let make: Option<BinaryMaker> = match self.peek().map(|t| &t.kind) {
            Some(TokenKind::Until) => Some(Formula::Until),
            Some(TokenKind::Release) => Some(Formula::Release),
            Some(TokenKind::WeakUntil) => Some(Formula::WeakUntil),
            _ => None,
        };
        let out = match make {
            Some(make) => {
                self.pos += 1;
                make(Box::new(lhs), Box::new(self.binary_temporal()?))
            }
            None => lhs,
        };
        self.depth -= 1;
        Ok(out)
    }

    /// Level 5: prefix operators, then an atom or a parenthesised formula.
    fn unary(&mut self) -> Result<Formula, ParseError> {
        let Some(tok) = self.peek().cloned() else {
            return Err(ParseError::UnexpectedEnd {
                column: self.end_column,
                expected: OPERAND,
            });
        };
        self.pos += 1;
        let wrap: Option<fn(Box<Formula>) -> Formula> = match tok.kind {
            TokenKind::Not => Some(Formula::Not),
            TokenKind::Next => Some(Formula::Next),
            TokenKind::Globally => Some(Formula::Globally),
            TokenKind::Finally => Some(Formula::Finally),
            _ => None,
        };
        if let Some(wrap) = wrap {
            self.enter()?;
            let inner = self.unary()?;
            self.depth -= 1;
            return Ok(wrap(Box::new(inner)));
        }
        match tok.kind {
            TokenKind::True => Ok(Formula::True),
            TokenKind::False => Ok(Formula::False),
            TokenKind::Ident(name) => {
                self.atom_columns.entry(name.clone()).or_insert(tok.column);
                Ok(Formula::Atom(name))
            }
            TokenKind::LParen => {
                let inner = self.implication()?;
                match self.peek() {
                    Some(Token {
                        kind: TokenKind::RParen,
                        ..
                    }) => {
                        self.pos += 1;
                        Ok(inner)
                    }
                    Some(t) => Err(ParseError::Unexpected {
                        column: t.column,
                        found: describe(&t.kind),
                        expected: "an operator or `)`",
                    }),
                    None => Err(ParseError::Unclosed { column: tok.column }),
                }
            }
            other => Err(ParseError::Unexpected {
                column: tok.column,
                found: describe(&other),
                expected: OPERAND,
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(s: &str) -> Formula {
        parse(s).unwrap_or_else(|e| panic!("{s}: {e}")).formula
    }
    fn a(s: &str) -> Box<Formula> {
        Box::new(Formula::atom(s))
    }

    #[test]
    fn the_report_formula_parses_with_spot_precedence() {
        let f = p("[]<> s && <> g1 && <> g2 && <> g3 && [] !obs");
        assert_eq!(
            f,
            p("((((G F s) && (F g1)) && (F g2)) && (F g3)) && (G (!obs))")
        );
        assert_eq!(f.conjuncts().len(), 5);
        assert_eq!(f.atoms(), vec!["g1", "g2", "g3", "obs", "s"]);
    }

    #[test]
    fn precedence_levels_match_spot() {
        // Unary binds tighter than U.
        assert_eq!(
            p("! a U b"),
            Formula::Until(Box::new(Formula::Not(a("a"))), a("b"))
        );
        assert_eq!(
            p("F a U b"),
            Formula::Until(Box::new(Formula::Finally(a("a"))), a("b"))
        );
        // U binds tighter than &&, && tighter than ||, || tighter than ->.
        assert_eq!(
            p("a && b U c"),
            Formula::And(a("a"), Box::new(Formula::Until(a("b"), a("c"))))
        );
        assert_eq!(
            p("a || b && c"),
            Formula::Or(a("a"), Box::new(Formula::And(a("b"), a("c"))))
        );
        assert_eq!(
            p("a || b -> c"),
            Formula::Implies(Box::new(Formula::Or(a("a"), a("b"))), a("c"))
        );
        // Right associativity of U/R/W and of -> and <->; left of && and ||.
        assert_eq!(
            p("a U b U c"),
            Formula::Until(a("a"), Box::new(Formula::Until(a("b"), a("c"))))
        );
        assert_eq!(
            p("a R b W c"),
            Formula::Release(a("a"), Box::new(Formula::WeakUntil(a("b"), a("c"))))
        );
        assert_eq!(
            p("a -> b <-> c"),
            Formula::Implies(a("a"), Box::new(Formula::Iff(a("b"), a("c"))))
        );
        assert_eq!(
            p("a && b && c"),
            Formula::And(Box::new(Formula::And(a("a"), a("b"))), a("c"))
        );
        assert_eq!(p("N a"), Formula::Next(a("a")));
    }

    #[test]
    fn display_round_trips() {
        for s in [
            "[]<> s && <> g1 && [] !obs",
            "a U (b R !c) -> X F G d",
            "(a <-> b) W true || false",
        ] {
            let f = p(s);
            assert_eq!(p(&f.to_string()), f, "{s} printed as {f}");
        }
    }

    #[test]
    fn errors_point_at_the_column() {
        let e = parse("a && && b").unwrap_err();
        assert_eq!(e.column(), 6, "{e}");
        let e = parse("F (a U b").unwrap_err();
        assert_eq!(e, ParseError::Unclosed { column: 3 });
        let e = parse("a b").unwrap_err();
        assert_eq!(e.column(), 3, "{e}");
        let e = parse("G !").unwrap_err();
        assert_eq!(
            e,
            ParseError::UnexpectedEnd {
                column: 4,
                expected: OPERAND
            }
        );
        assert_eq!(parse("").unwrap_err().column(), 1);
        assert_eq!(parse("a # b").unwrap_err().column(), 3);
        assert_eq!(parse("a )").unwrap_err().column(), 3);
        let deep = "(".repeat(10_000) + "a" + &")".repeat(10_000);
        assert!(matches!(parse(&deep), Err(ParseError::TooDeep { .. })));
        let deep_not = "!".repeat(10_000) + "a";
        assert!(matches!(parse(&deep_not), Err(ParseError::TooDeep { .. })));
    }

    #[test]
    fn atom_columns_are_first_occurrences() {
        let pf = parse("F g1 && G (g1 -> F s)").unwrap();
        assert_eq!(pf.atom_columns["g1"], 3);
        assert_eq!(pf.atom_columns["s"], 20);
    }
}
