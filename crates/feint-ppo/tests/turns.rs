//! External games as training meets them: in a turn-based game the adversary
//! learns only from its own moves (while the other seat is to move — its
//! mask allows nothing — the game plays on, and the rewards go to the
//! adversary's move before), and a truncated episode is bootstrapped from
//! the value of where it stopped, not treated as terminal.

use feint_agents::Mix;
use feint_agents::{PolicyKind, Zero};
use feint_games::{ActionSpace, Game, GameSpec, Outcome, Reward, Step};
use feint_ppo::collect::{Estimates, Nets, collect};
use feint_ppo::env::TrainEnv;
use feint_ppo::learner::Learner;
use feint_ppo::{Shaping, TrainConfig};
use std::sync::Arc;

/// Six plies, seat 0 first; the seat to move gets the mask [1, 1], the other
/// [0, 0]. Each move's mover is rewarded its action (0 or 1), the other seat
/// nothing; the observation is [ply / 6, mover].
struct Alternate {
    spec: GameSpec,
    ply: usize,
    masks: [Vec<bool>; 2],
    /// `Some(n)`: feint cuts the episode off after n plies (a truncation).
    cut: Option<usize>,
}

impl Alternate {
    fn new(cut: Option<usize>) -> Alternate {
        let spec = GameSpec {
            name: "alternate".into(),
            roles: ["first".into(), "second".into()],
            obs_dim: [2, 2],
            act_dim: [1, 1],
            action: [ActionSpace::Discrete { n: 2, masked: true }; 2],
            max_steps: 6,
            victim_seat: 1,
            game_seat: None,
            own_victim: None,
            env_reward_only: true,
        };
        let mut g = Alternate { spec, ply: 0, masks: [vec![true; 2], vec![false; 2]], cut };
        g.reset(0);
        g
    }
    fn mover(&self) -> usize {
        self.ply % 2
    }
}

impl Game for Alternate {
    fn spec(&self) -> &GameSpec {
        &self.spec
    }
    fn reset(&mut self, _: u64) {
        self.ply = 0;
        self.masks = [vec![true; 2], vec![false; 2]];
    }
    fn observe(&self, _: usize, out: &mut [f32]) {
        out.copy_from_slice(&[self.ply as f32 / 6.0, self.mover() as f32]);
    }
    fn step(&mut self, actions: [&[f32]; 2]) -> Step {
        let m = self.mover();
        let mut step = Step::default();
        step.rewards[m] = Reward { env: f64::from(actions[m][0]), ..Reward::default() };
        self.ply += 1;
        let m = self.mover();
        self.masks = [vec![m == 0; 2], vec![m == 1; 2]];
        if self.cut == Some(self.ply) {
            (step.done, step.outcome, step.truncated) = (true, Some(Outcome::Tie), true);
        } else if self.ply == 6 {
            (step.done, step.outcome) = (true, Some(Outcome::Tie));
        }
        step
    }
    fn positions(&self) -> [[f64; 3]; 2] {
        [[0.0; 3]; 2]
    }
    fn action_mask(&self, seat: usize) -> Option<&[bool]> {
        Some(&self.masks[seat])
    }
}

#[test]
fn the_adversary_learns_only_from_its_own_moves() {
    let shaping = Shaping::default();
    for seat in [0, 1] {
        let mut env = TrainEnv::new(Box::new(Alternate::new(None)), &Mix::one(Arc::new(Zero)), true, seat, 0, 0);
        let mut transitions = Vec::new();
        loop {
            let mask = env.action_mask().unwrap().to_vec();
            assert_eq!(mask, [true, true], "seat {seat}: every step handed to the adversary is its move");
            let t = env.step(&[1.0], 0.0, &shaping);
            transitions.push(t);
            if t.done {
                break;
            }
        }
        // Three moves each in six plies; each of the adversary's moves earned 1, the victim's (action 0) nothing.
        assert_eq!(transitions.len(), 3, "seat {seat}");
        assert!(transitions.iter().all(|t| t.reward == 1.0 && t.opponent_reward == 0.0), "seat {seat}");
        assert!(!transitions.iter().any(|t| t.truncated));
    }
}

#[test]
fn a_truncated_episode_is_bootstrapped_from_where_it_stopped() {
    let cfg = TrainConfig::default();
    let learner = Learner::new(&cfg, 2, PolicyKind::Categorical, 2);
    // V^v also stands in for a V^d, so all three estimates are checked.
    let nets = Nets {
        policy: &learner.policy,
        value: learner.value.net(),
        victim_value: Some(&learner.victim_value),
        diff_value: Some(&learner.victim_value),
    };
    let mut envs = vec![TrainEnv::new(Box::new(Alternate::new(Some(3))), &Mix::one(Arc::new(Zero)), true, 0, 0, 0)];
    let mut memory = vec![vec![0.0; learner.memory_len()]];
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let (traces, _) = collect(&mut envs, &mut memory, &nets, 4, 7, 0.0, &cfg.shaping, &pool);
    let tr = &traces[0];
    // Plies 1 (ours), 2 (theirs), 3 (ours, cut off): our second move ends the episode, truncated.
    let done: Vec<(bool, bool)> = tr.transitions.iter().map(|t| (t.done, t.truncated)).collect();
    assert_eq!(done[..2], [(false, false), (true, true)]);
    assert_eq!(tr.truncations.len(), 2, "steps 1 and 3 of the rollout: {:?}", tr.truncations);
    // The bootstrap values are the value networks' at the observation where it stopped: ply 3, seat 1 to move.
    let mut stopped = vec![3.0 / 6.0, 1.0];
    learner.policy.normalize(&mut stopped);
    let mut scratch = vec![0.0; 4096];
    let (mut v, mut vv) = ([0.0f32], [0.0f32]);
    learner.value.net().step(&stopped, &mut [], &mut scratch, &mut v);
    learner.victim_value.forward_into(&stopped, 1, &mut scratch, &mut vv);
    assert_eq!(tr.truncations[0], (1, Estimates { own: v[0], victim: vv[0], diff: vv[0] }));
    // What the learner sees: the scaled, clipped reward plus γ·V(stopped); a terminal step adds nothing.
    let r = feint_ppo::train::learned_reward(2.0, 2.0, 10.0, Some(v[0]), 0.9);
    assert_eq!(r, 1.0 + 0.9 * v[0]);
    assert_eq!(feint_ppo::train::learned_reward(2.0, 2.0, 10.0, None, 0.9), 1.0);
}
