//! PROTAMP-RRT's probabilistic model (thesis §2.2.2) and its update rule (Algorithm 2).
//!
//! For each action a: an environmental probability P_e(a) = N_e / D_e, object conditional
//! probabilities P_c(a | c) = N_c / D_c for the object/pose pairs c that have hindered it, and
//! the symbolic states where its sub-goal was reached. P(a | s) is 1 in a solved state, else
//! P_e(a) times the P_c(a | c) of every pair in C(a) that holds in s (equation 2.1).

use std::collections::{HashMap, HashSet};

use super::state::{Pair, SymState};

/// The model's constants (thesis §2.3.1 defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbParams {
    /// Initial environmental probability N_0^e / D_0^e.
    pub n0e: u32,
    /// See `n0e`.
    pub d0e: u32,
    /// Initial object conditional probability N_0^c / D_0^c.
    pub n0c: u32,
    /// See `n0c`.
    pub d0c: u32,
    /// After a success, a probability below N_min / D_min is restored to it.
    pub nmin: u32,
    /// See `nmin`.
    pub dmin: u32,
}

impl Default for ProbParams {
    fn default() -> Self {
        ProbParams {
            n0e: 45,
            d0e: 50,
            n0c: 49,
            d0c: 50,
            nmin: 30,
            dmin: 50,
        }
    }
}

/// A ratio N / D of two counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ratio {
    /// Numerator.
    pub n: u32,
    /// Denominator.
    pub d: u32,
}

impl Ratio {
    /// N / D.
    pub fn value(self) -> f64 {
        f64::from(self.n) / f64::from(self.d)
    }

    fn decrease(&mut self) {
        self.d = self.d.saturating_add(1);
    }

    /// One more success; below N_min / D_min it is restored to that.
    fn increase(&mut self, p: &ProbParams) {
        self.n = self.n.saturating_add(1);
        self.d = self.d.saturating_add(1);
        if self.value() < f64::from(p.nmin) / f64::from(p.dmin) {
            *self = Ratio {
                n: p.nmin,
                d: p.dmin,
            };
        }
    }
}

/// What one sample towards action a's sub-goal came to (the branches of Algorithm 2).
#[derive(Debug, Clone, PartialEq)]
pub enum Sample<'a> {
    /// The sub-goal configuration itself collides with these pairs (line 1): the action can
    /// never succeed while any of them holds. `environment`: it also meets the static scene,
    /// so it never succeeds in any state.
    GoalUnreachable {
        /// The pairs it collides with.
        pairs: &'a [Pair],
        /// Whether it also collides with the environment.
        environment: bool,
    },
    /// A sample collided (lines 4-7): with the environment and/or these pairs.
    Collision {
        /// Whether the environment (static solids, the robot itself) was hit.
        environment: bool,
        /// The object/pose pairs hit.
        pairs: &'a [Pair],
    },
    /// A collision-free sample; `closest`: nearer the sub-goal than every configuration of the
    /// tree in the same symbolic state (lines 9-13 count only those).
    Free {
        /// See above.
        closest: bool,
    },
}

/// The model of one action.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionProb {
    /// P_e(a).
    pub env: Ratio,
    /// P_e(a) is 0: the sub-goal meets the static environment.
    pub env_zero: bool,
    /// C(a) with P_c(a | c).
    pub pairs: HashMap<Pair, Ratio>,
    /// Pairs with P_c(a | c) = 0 (the sub-goal collides with them). Kept apart from `pairs`:
    /// a later success elsewhere must not restore them to N_min / D_min.
    pub zero: HashSet<Pair>,
    /// P_S(a): states where the sub-goal was reached.
    pub solved: HashSet<SymState>,
}

/// The probabilistic model of every action (created on first use with the initial values).
#[derive(Debug, Clone)]
pub struct ProbModel {
    params: ProbParams,
    actions: HashMap<usize, ActionProb>,
}

impl ProbModel {
    /// An empty model: every action at P_e = N_0^e / D_0^e with no pair.
    pub fn new(params: ProbParams) -> ProbModel {
        ProbModel {
            params,
            actions: HashMap::new(),
        }
    }

    /// The constants.
    pub fn params(&self) -> &ProbParams {
        &self.params
    }

    /// The model of action `a`, if it has been updated.
    pub fn action(&self, a: usize) -> Option<&ActionProb> {
        self.actions.get(&a)
    }

    fn entry(&mut self, a: usize) -> &mut ActionProb {
        let p = self.params;
        self.actions.entry(a).or_insert_with(|| ActionProb {
            env: Ratio { n: p.n0e, d: p.d0e },
            env_zero: false,
            pairs: HashMap::new(),
            zero: HashSet::new(),
            solved: HashSet::new(),
        })
    }

    /// P(a | s), equation 2.1 (1 in a solved state).
    pub fn p(&self, a: usize, s: &SymState) -> f64 {
        match self.actions.get(&a) {
            None => f64::from(self.params.n0e) / f64::from(self.params.d0e),
            Some(m) if m.solved.contains(s) => 1.0,
            Some(m) if m.env_zero => 0.0,
            Some(m) => m.env.value() * self.p_obj(a, s),
        }
    }

    /// P_obj(a | s): the product of P_c(a | c) over the pairs of C(a) that hold in s (1 in a
    /// solved state).
    pub fn p_obj(&self, a: usize, s: &SymState) -> f64 {
        let Some(m) = self.actions.get(&a) else {
            return 1.0;
        };
        if m.solved.contains(s) {
            return 1.0;
        }
        if m.zero.iter().any(|c| s.holds(*c)) {
            return 0.0;
        }
        m.pairs
            .iter()
            .filter(|(c, _)| s.holds(**c))
            .map(|(_, r)| r.value())
            .product()
    }

    /// Algorithm 2: update action `a`'s model after a sample taken in state `s`.
    pub fn update(&mut self, a: usize, s: &SymState, sample: &Sample) {
        let params = self.params;
        let m = self.entry(a);
        match sample {
            Sample::GoalUnreachable { pairs, environment } => {
                m.zero.extend(pairs.iter().copied());
                m.env_zero |= *environment;
            }
            Sample::Collision { environment, pairs } => {
                if *environment {
                    m.env.decrease();
                }
                for c in pairs.iter() {
                    match m.pairs.get_mut(c) {
                        Some(r) => r.decrease(),
                        None => {
                            m.pairs.insert(
                                *c,
                                Ratio {
                                    n: params.n0c,
                                    d: params.d0c,
                                },
                            );
                        }
                    }
                }
            }
            Sample::Free { closest: true } => {
                m.env.increase(&params);
                for (c, r) in m.pairs.iter_mut() {
                    if s.holds(*c) {
                        r.increase(&params);
                    }
                }
            }
            Sample::Free { closest: false } => {}
        }
    }

    /// SetSolved: the sub-goal of `a` was reached in `s`; P_e(a) becomes 1.
    pub fn set_solved(&mut self, a: usize, s: &SymState) {
        let m = self.entry(a);
        m.solved.insert(s.clone());
        m.env = Ratio {
            n: m.env.d,
            d: m.env.d,
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(at: &[u32]) -> SymState {
        SymState {
            at: at.to_vec(),
            held: None,
        }
    }

    #[test]
    fn each_branch_of_algorithm_2() {
        let mut m = ProbModel::new(ProbParams::default());
        let s = state(&[0, 1]);
        let other = state(&[2, 1]);
        let c0 = Pair {
            object: 0,
            location: 0,
        };
        let c1 = Pair {
            object: 1,
            location: 1,
        };
        // Untouched: N_0^e / D_0^e.
        assert!((m.p(7, &s) - 0.9).abs() < 1e-12);
        // Collision with the environment and a new pair: D_e + 1, the pair at N_0^c / D_0^c.
        m.update(
            7,
            &s,
            &Sample::Collision {
                environment: true,
                pairs: &[c0],
            },
        );
        let a = m.action(7).unwrap();
        assert_eq!(a.env, Ratio { n: 45, d: 51 });
        assert_eq!(a.pairs[&c0], Ratio { n: 49, d: 50 });
        assert!((m.p(7, &s) - 45.0 / 51.0 * 0.98).abs() < 1e-12);
        // The pair does not hold in `other`: only P_e counts there.
        assert!((m.p(7, &other) - 45.0 / 51.0).abs() < 1e-12);
        // A pair seen again: D_c + 1; no environment hit: P_e unchanged.
        m.update(
            7,
            &s,
            &Sample::Collision {
                environment: false,
                pairs: &[c0],
            },
        );
        assert_eq!(m.action(7).unwrap().pairs[&c0], Ratio { n: 49, d: 51 });
        assert_eq!(m.action(7).unwrap().env, Ratio { n: 45, d: 51 });
        // A free sample that is not the closest: nothing changes.
        let before = m.action(7).unwrap().clone();
        m.update(7, &s, &Sample::Free { closest: false });
        assert_eq!(m.action(7).unwrap(), &before);
        // The closest free sample in `other` raises P_e but not c0 (it does not hold there).
        m.update(7, &other, &Sample::Free { closest: true });
        assert_eq!(m.action(7).unwrap().env, Ratio { n: 46, d: 52 });
        assert_eq!(m.action(7).unwrap().pairs[&c0], Ratio { n: 49, d: 51 });
        // ... and in `s` raises both.
        m.update(7, &s, &Sample::Free { closest: true });
        assert_eq!(m.action(7).unwrap().env, Ratio { n: 47, d: 53 });
        assert_eq!(m.action(7).unwrap().pairs[&c0], Ratio { n: 50, d: 52 });
        // The restore rule: many collisions, then one success brings P_e back to 30 / 50.
        for _ in 0..100 {
            m.update(
                7,
                &s,
                &Sample::Collision {
                    environment: true,
                    pairs: &[],
                },
            );
        }
        assert!(m.action(7).unwrap().env.value() < 0.6);
        m.update(7, &s, &Sample::Free { closest: true });
        assert_eq!(m.action(7).unwrap().env, Ratio { n: 30, d: 50 });
        // Goal unreachable with c1: P(a | s) = 0 wherever c1 holds, and stays 0 after successes.
        m.update(
            7,
            &s,
            &Sample::GoalUnreachable {
                pairs: &[c1],
                environment: false,
            },
        );
        assert_eq!(m.p(7, &s), 0.0);
        m.update(7, &s, &Sample::Free { closest: true });
        assert_eq!(m.p(7, &s), 0.0);
        assert!(m.p(7, &state(&[0, 2])) > 0.0);
        // Solved: 1 in that state, P_e = 1 elsewhere.
        m.set_solved(7, &other);
        assert_eq!(m.p(7, &other), 1.0);
        assert_eq!(m.action(7).unwrap().env.value(), 1.0);
        // An environment-blocked sub-goal is 0 everywhere but where it was solved.
        m.update(
            8,
            &s,
            &Sample::GoalUnreachable {
                pairs: &[],
                environment: true,
            },
        );
        assert_eq!(m.p(8, &other), 0.0);
    }
}
