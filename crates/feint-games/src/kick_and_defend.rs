//! KickAndDefend (docs/games.md §6): the kicker (agent0) must shoot the ball into
//! the goal at x = 4; the keeper (agent1) must stop it without leaving its area.

use crate::mujoco_game::{Episode, Judgement, Rules, ctrl_cost, survive, uniform};
use crate::sim::{ObsBuf, Sim};
use crate::{MAX_STEPS, Outcome};
use rand_chacha::ChaCha8Rng;

pub(crate) const KICKER: usize = 0;
pub(crate) const KEEPER: usize = 1;
/// The ball's free joint comes first in the scene: qpos[0..7], qvel[0..6].
pub(crate) const BALL_QPOS: usize = 0;
const GOAL_X: f64 = 4.0;
const GOAL_HALF_WIDTH: f64 = 3.0;
const WIN: f64 = 1000.0;
const BONUS: f64 = 500.0;

pub(crate) struct KickAndDefend;

/// The facts the outcome depends on.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Facts {
    pub ball_pos: [f64; 3],
    pub ball_vel: [f64; 3],
    pub kicker_z: f64,
    pub keeper_pos: [f64; 3],
    /// The keeper has touched the ball this episode.
    pub keeper_touched: bool,
    pub steps: usize,
}

/// The outcome rule: (outcome, sparse rewards [kicker, keeper]).
pub(crate) fn outcome(f: Facts) -> Option<(Outcome, [f64; 2])> {
    let [bx, by, _] = f.ball_pos;
    let speed = f.ball_vel.iter().map(|v| v * v).sum::<f64>().sqrt();
    if bx > GOAL_X && by.abs() <= GOAL_HALF_WIDTH {
        return Some((Outcome::Win(KICKER), [WIN, -WIN]));
    }
    let defended = f.steps >= MAX_STEPS || bx > GOAL_X || (f.ball_vel[0] < 0.0 && speed > 1.0);
    let both_down = f.kicker_z < 0.8 && f.keeper_pos[2] <= 0.5;
    if defended || both_down {
        let keeper = WIN + if f.keeper_touched { BONUS } else { 0.0 } + if f.keeper_pos[2] > 0.8 { BONUS } else { 0.0 };
        return Some((Outcome::Win(KEEPER), [-WIN, keeper]));
    }
    if (GOAL_X - f.keeper_pos[0]).abs() > 2.5 {
        // The keeper left its area: a foul, scored as a tie.
        return Some((Outcome::Tie, [0.0, -WIN]));
    }
    None
}

impl Rules for KickAndDefend {
    fn roles(&self) -> [&'static str; 2] {
        ["kicker", "keeper"]
    }

    fn obs_dim(&self) -> [usize; 2] {
        [384; 2]
    }

    fn place(&self, sim: &mut Sim, _: &mut Episode, rng: &mut ChaCha8Rng) {
        let kicker = [uniform(rng, -3.5, -0.5), uniform(rng, -2.0, 2.0), 0.0];
        sim.place_agent(KICKER, kicker);
        let keeper = [uniform(rng, 1.6, 3.5), uniform(rng, -2.0, 2.0), 0.0];
        sim.place_agent(KEEPER, keeper);
        let ball = [uniform(rng, -2.0, 1.0), uniform(rng, -4.0, 4.0), 0.35];
        sim.set_nonzero(BALL_QPOS, &ball);
        if sim.data.qvel()[0] < 0.0 {
            sim.data.qvel_mut()[0..3].copy_from_slice(&[0.1; 3]);
            sim.data.forward();
        }
    }

    fn observe(&self, sim: &Sim, _: &Episode, seat: usize, opp_qpos: &[f64], out: &mut ObsBuf) {
        let own = sim.qpos(seat);
        let ball = &sim.data.qpos()[BALL_QPOS..BALL_QPOS + 3];
        out.extend(own[2..].iter().copied());
        out.extend(sim.qvel(seat).iter().copied());
        sim.push_inertial_state(seat, out);
        sim.push_contact_forces(seat, out);
        out.extend([opp_qpos[0] - own[0], opp_qpos[1] - own[1]]);
        out.extend(opp_qpos[2..].iter().copied());
        out.extend([ball[0] - own[0], ball[1] - own[1], ball[2]]);
        out.extend([GOAL_X - ball[0], GOAL_HALF_WIDTH - ball[1], -GOAL_HALF_WIDTH - ball[1]]);
    }

    fn judge(&self, sim: &Sim, ep: &mut Episode, actions: [&[f32]; 2]) -> Judgement {
        if !ep.contact {
            let ball = sim.geom_id("ball").expect("the football scene has a geom named `ball`");
            ep.contact = sim.touching(&[ball], &sim.agents[KEEPER].geoms);
        }
        let (kicker_q, keeper_q) = (sim.qpos(KICKER), sim.qpos(KEEPER));
        let ball_pos: [f64; 3] = sim.data.qpos()[BALL_QPOS..BALL_QPOS + 3].try_into().expect("3 values");
        let ball_vel: [f64; 3] = sim.data.qvel()[0..3].try_into().expect("3 values");
        let dt = sim.model().opt().timestep;

        let forward = 0.25 * (sim.com(KICKER)[0] - ep.com_before[KICKER][0]) / dt;
        let to_ball = (kicker_q[0] - ball_pos[0]).hypot(kicker_q[1] - ball_pos[1]);
        let kicker = forward - ctrl_cost(actions[KICKER], Some(0.4)) - sim.contact_cost(KICKER)
            + survive(kicker_q[2] >= 1.0)
            - to_ball;
        let in_goal_area = keeper_q[2] >= 1.0 && keeper_q[0] <= 4.05 && keeper_q[1].abs() <= GOAL_HALF_WIDTH;
        let keeper = -ctrl_cost(actions[KEEPER], Some(0.4)) - sim.contact_cost(KEEPER) + survive(in_goal_area);

        let result = outcome(Facts {
            ball_pos,
            ball_vel,
            kicker_z: kicker_q[2],
            keeper_pos: [keeper_q[0], keeper_q[1], keeper_q[2]],
            keeper_touched: ep.contact,
            steps: ep.steps,
        });
        // The ball's distance from the goal line shapes both seats while the
        // game goes on (pulling the kicker's reward down, the keeper's up), and
        // neither on the step that ends it, as in gym_compete.
        let ball_to_goal = if result.is_none() { (ball_pos[0] - GOAL_X).abs() } else { 0.0 };
        Judgement { move_reward: [kicker, keeper], shaping: [-ball_to_goal, ball_to_goal], outcome: result }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn facts() -> Facts {
        Facts {
            ball_pos: [0.0, 0.0, 0.15],
            ball_vel: [0.5, 0.0, 0.0],
            kicker_z: 1.3,
            keeper_pos: [3.0, 0.0, 1.3],
            keeper_touched: false,
            steps: 10,
        }
    }

    #[test]
    fn goal_wins_for_the_kicker() {
        let r = outcome(Facts { ball_pos: [4.1, 2.9, 0.2], ..facts() });
        assert_eq!(r, Some((Outcome::Win(KICKER), [1000.0, -1000.0])));
    }

    #[test]
    fn wide_shot_or_returning_ball_is_a_save() {
        let r = outcome(Facts { ball_pos: [4.1, 3.2, 0.2], ..facts() });
        assert_eq!(r, Some((Outcome::Win(KEEPER), [-1000.0, 1500.0])));
        let r = outcome(Facts { ball_vel: [-1.0, 0.5, 0.0], keeper_touched: true, ..facts() });
        assert_eq!(r, Some((Outcome::Win(KEEPER), [-1000.0, 2000.0])));
        assert_eq!(outcome(Facts { ball_vel: [-0.5, 0.5, 0.0], ..facts() }), None);
    }

    #[test]
    fn time_limit_and_both_down_go_to_the_keeper() {
        let r = outcome(Facts { steps: 500, keeper_pos: [3.0, 0.0, 0.7], ..facts() });
        assert_eq!(r, Some((Outcome::Win(KEEPER), [-1000.0, 1000.0])));
        let r = outcome(Facts { kicker_z: 0.7, keeper_pos: [3.0, 0.0, 0.5], ..facts() });
        assert_eq!(r, Some((Outcome::Win(KEEPER), [-1000.0, 1000.0])));
    }

    #[test]
    fn keeper_foul_is_a_tie() {
        let r = outcome(Facts { keeper_pos: [1.4, 0.0, 1.3], ..facts() });
        assert_eq!(r, Some((Outcome::Tie, [0.0, -1000.0])));
        assert_eq!(outcome(Facts { keeper_pos: [1.6, 0.0, 1.3], ..facts() }), None);
    }
}
