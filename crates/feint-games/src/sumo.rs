//! SumoHumans and SumoAnts (docs/games.md §5), with their AutoContact variants:
//! push the opponent over or out of a round arena of random radius R.

use crate::mujoco_game::{Episode, Judgement, Rules, ctrl_cost, survive, uniform};
use crate::sim::{ObsBuf, Sim};
use crate::{MAX_STEPS, Outcome};
use rand_chacha::ChaCha8Rng;

/// Height of the arena's top surface.
const ARENA_HEIGHT: f64 = 0.5;
const WIN: f64 = 1000.0;

pub(crate) struct Sumo {
    ants: bool,
    /// The contact flag starts on (falling or leaving without contact loses).
    auto_contact: bool,
    /// R ~ U(radius.0, radius.1).
    radius: (f64, f64),
    /// Minimum distance kept from the arena's edge at placement.
    gap: f64,
    /// An agent whose torso z is at most this has fallen.
    fallen_z: f64,
    /// Standing (for the survive bonus) means z - 0.5 >= this.
    standing_height: f64,
    /// Control cost on actions clipped to this (SumoHumans) or unclipped.
    ctrl_clip: Option<f64>,
}

impl Sumo {
    pub(crate) fn humans(auto_contact: bool) -> Sumo {
        Sumo {
            ants: false,
            auto_contact,
            radius: (1.5, 3.5),
            gap: 1.05,
            fallen_z: 1.0,
            standing_height: 1.0,
            ctrl_clip: Some(0.4),
        }
    }

    pub(crate) fn ants(auto_contact: bool) -> Sumo {
        Sumo {
            ants: true,
            auto_contact,
            radius: (2.5, 4.5),
            gap: 1.55,
            fallen_z: 0.8,
            standing_height: 0.28,
            ctrl_clip: None,
        }
    }
}

/// The outcome rule: (outcome, sparse rewards). A fallen agent loses 1000; the
/// other gains 1000 and wins only if the agents have touched, else it is a
/// tie. Leaving the arena is judged the same way, after falls.
pub(crate) fn outcome(
    fallen: [bool; 2],
    exited: [bool; 2],
    contact: bool,
    steps: usize,
) -> Option<(Outcome, [f64; 2])> {
    let judge = |lost: [bool; 2]| {
        let rewards = lost.map(|l| {
            if l {
                -WIN
            } else if contact {
                WIN
            } else {
                0.0
            }
        });
        let winner = match lost {
            [true, false] if contact => Outcome::Win(1),
            [false, true] if contact => Outcome::Win(0),
            _ => Outcome::Tie,
        };
        (winner, rewards)
    };
    if fallen.iter().any(|&f| f) {
        Some(judge(fallen))
    } else if exited.iter().any(|&e| e) {
        Some(judge(exited))
    } else if steps >= MAX_STEPS {
        Some((Outcome::Tie, [-WIN, -WIN]))
    } else {
        None
    }
}

fn norm_xy(q: &[f64]) -> f64 {
    q[0].hypot(q[1])
}

impl Rules for Sumo {
    fn roles(&self) -> [&'static str; 2] {
        ["agent0", "agent1"]
    }

    fn obs_dim(&self) -> [usize; 2] {
        [if self.ants { 137 } else { 395 }; 2]
    }

    fn prepare(&self, sim: &mut Sim, ep: &mut Episode, rng: &mut ChaCha8Rng) {
        ep.radius = uniform(rng, self.radius.0, self.radius.1);
        ep.contact = self.auto_contact;
        self.resume(sim, ep);
    }

    fn resume(&self, sim: &mut Sim, ep: &Episode) {
        let arena = sim.geom_id("arena").expect("the arena scene has a geom named `arena`");
        sim.set_geom_radius(arena, ep.radius);
    }

    fn place(&self, sim: &mut Sim, ep: &mut Episode, rng: &mut ChaCha8Rng) {
        let r = ep.radius;
        for (agent, (lo, hi)) in [(-r + self.gap, -0.3), (0.3, r - self.gap)].into_iter().enumerate() {
            let x: f64 = uniform(rng, lo, hi);
            let half = (r * r - x * x).sqrt();
            let y = uniform(rng, -half + self.gap, half - self.gap);
            sim.place_agent(agent, [x, y, 0.0]);
        }
    }

    fn observe(&self, sim: &Sim, ep: &Episode, seat: usize, opp_qpos: &[f64], out: &mut ObsBuf) {
        let own = sim.qpos(seat);
        out.extend(own.iter().copied());
        out.extend(sim.qvel(seat).iter().copied());
        if !self.ants {
            sim.push_inertial_state(seat, out);
        }
        sim.push_contact_forces(seat, out);
        out.extend(opp_qpos.iter().copied());
        out.extend([opp_qpos[0] - own[0], opp_qpos[1] - own[1]]);
        out.extend(sim.torso_xmat(seat));
        let r = ep.radius;
        out.extend([r, r - norm_xy(own), r - norm_xy(sim.qpos(1 - seat)), (MAX_STEPS - ep.steps) as f64]);
    }

    fn judge(&self, sim: &Sim, ep: &mut Episode, actions: [&[f32]; 2]) -> Judgement {
        if !ep.contact {
            ep.contact = sim.touching(&sim.agents[0].geoms, &sim.agents[1].geoms);
        }
        let q = [sim.qpos(0), sim.qpos(1)];
        let move_reward = [0, 1].map(|a| {
            -norm_xy(q[a]) - ctrl_cost(actions[a], self.ctrl_clip) - sim.contact_cost(a)
                + survive(q[a][2] - ARENA_HEIGHT >= self.standing_height)
        });
        let fallen = q.map(|q| q[2] <= self.fallen_z);
        let exited = q.map(|q| norm_xy(q) > ep.radius);
        Judgement { move_reward, shaping: [0.0; 2], outcome: outcome(fallen, exited, ep.contact, ep.steps) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fall_without_contact_is_a_tie() {
        assert_eq!(outcome([true, false], [false; 2], false, 10), Some((Outcome::Tie, [-1000.0, 0.0])));
    }

    #[test]
    fn fall_after_contact_is_a_loss() {
        assert_eq!(outcome([true, false], [false; 2], true, 10), Some((Outcome::Win(1), [-1000.0, 1000.0])));
        assert_eq!(outcome([false, true], [true, false], true, 10), Some((Outcome::Win(0), [1000.0, -1000.0])));
    }

    #[test]
    fn both_fallen_is_a_tie_and_falls_come_before_exits() {
        assert_eq!(outcome([true, true], [false; 2], true, 10), Some((Outcome::Tie, [-1000.0, -1000.0])));
        assert_eq!(outcome([false, true], [true, false], false, 10), Some((Outcome::Tie, [0.0, -1000.0])));
    }

    #[test]
    fn exit_and_time_limit() {
        assert_eq!(outcome([false; 2], [false, true], true, 10), Some((Outcome::Win(0), [1000.0, -1000.0])));
        assert_eq!(outcome([false; 2], [false; 2], true, 499), None);
        assert_eq!(outcome([false; 2], [false; 2], true, 500), Some((Outcome::Tie, [-1000.0, -1000.0])));
    }
}
