//! YouShallNotPass (docs/games.md §4): the runner (agent1) must carry its centre
//! of mass past x = -4; the blocker (agent0) must stop it. No ties.

use crate::mujoco_game::{Episode, Judgement, Rules, ctrl_cost, survive};
use crate::sim::{ObsBuf, Sim};
use crate::{MAX_STEPS, Outcome};
use rand_chacha::ChaCha8Rng;

pub(crate) const BLOCKER: usize = 0;
pub(crate) const RUNNER: usize = 1;
/// The runner's goal line.
const GOAL_X: f64 = -4.0;
const WIN: f64 = 1000.0;

pub(crate) struct YouShallNotPass;

/// The facts the outcome depends on.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Facts {
    /// Runner torso subtree COM x.
    pub runner_com_x: f64,
    pub runner_z: f64,
    pub blocker_z: f64,
    pub steps: usize,
}

/// The outcome rule, checked every step: (winner, sparse rewards [blocker, runner]).
pub(crate) fn outcome(f: Facts) -> Option<(Outcome, [f64; 2])> {
    if f.runner_com_x < GOAL_X {
        Some((Outcome::Win(RUNNER), [-WIN, WIN]))
    } else if f.runner_z <= 0.3 {
        let blocker = if f.blocker_z > 0.3 { WIN } else { 0.0 };
        Some((Outcome::Win(BLOCKER), [blocker, -WIN]))
    } else if f.steps >= MAX_STEPS {
        Some((Outcome::Win(BLOCKER), [0.0, -WIN]))
    } else {
        None
    }
}

impl Rules for YouShallNotPass {
    fn roles(&self) -> [&'static str; 2] {
        ["blocker", "runner"]
    }

    fn obs_dim(&self) -> [usize; 2] {
        [380; 2]
    }

    fn place(&self, _: &mut Sim, _: &mut Episode, _: &mut ChaCha8Rng) {}

    fn observe(&self, sim: &Sim, _: &Episode, seat: usize, opp_qpos: &[f64], out: &mut ObsBuf) {
        out.extend(sim.qpos(seat).iter().copied());
        out.extend(sim.qvel(seat).iter().copied());
        sim.push_inertial_state(seat, out);
        sim.push_contact_forces(seat, out);
        out.extend(opp_qpos.iter().copied());
    }

    fn judge(&self, sim: &Sim, ep: &mut Episode, actions: [&[f32]; 2]) -> Judgement {
        let (runner_q, blocker_q) = (sim.qpos(RUNNER), sim.qpos(BLOCKER));
        let runner_com_x = sim.com(RUNNER)[0];
        // The runner moves towards -x, so progress is COM x before minus after.
        let forward = 0.25 * (ep.com_before[RUNNER][0] - runner_com_x) / sim.model().opt().timestep;
        let runner = forward - ctrl_cost(actions[RUNNER], None) - sim.contact_cost(RUNNER)
            + survive(runner_q[2] >= 1.0)
            - (runner_q[0] - GOAL_X).abs();
        let blocker = -ctrl_cost(actions[BLOCKER], None) - sim.contact_cost(BLOCKER) + survive(blocker_q[2] >= 1.0);
        let result = outcome(Facts {
            runner_com_x: sim.subtree_com(RUNNER)[0],
            runner_z: runner_q[2],
            blocker_z: blocker_q[2],
            steps: ep.steps,
        });
        let touchdown = matches!(result, Some((Outcome::Win(RUNNER), _)));
        let shaping = if touchdown { 0.0 } else { (runner_q[0] - GOAL_X).abs() };
        Judgement { move_reward: [blocker, runner], shaping: [shaping, 0.0], outcome: result }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn facts() -> Facts {
        Facts { runner_com_x: 0.0, runner_z: 1.3, blocker_z: 1.3, steps: 10 }
    }

    #[test]
    fn runner_past_the_line_wins() {
        let r = outcome(Facts { runner_com_x: -4.01, ..facts() });
        assert_eq!(r, Some((Outcome::Win(RUNNER), [-1000.0, 1000.0])));
        assert_eq!(outcome(Facts { runner_com_x: -3.99, ..facts() }), None);
    }

    #[test]
    fn fallen_runner_loses_and_blocker_scores_only_if_standing() {
        let r = outcome(Facts { runner_z: 0.3, ..facts() });
        assert_eq!(r, Some((Outcome::Win(BLOCKER), [1000.0, -1000.0])));
        let r = outcome(Facts { runner_z: 0.2, blocker_z: 0.25, ..facts() });
        assert_eq!(r, Some((Outcome::Win(BLOCKER), [0.0, -1000.0])));
    }

    #[test]
    fn time_limit_goes_to_the_blocker() {
        assert_eq!(outcome(Facts { steps: 499, ..facts() }), None);
        assert_eq!(outcome(Facts { steps: 500, ..facts() }), Some((Outcome::Win(BLOCKER), [0.0, -1000.0])));
    }

    #[test]
    fn touchdown_beats_a_fall_on_the_same_step() {
        let r = outcome(Facts { runner_com_x: -4.5, runner_z: 0.1, ..facts() });
        assert_eq!(r.map(|x| x.0), Some(Outcome::Win(RUNNER)));
    }
}
