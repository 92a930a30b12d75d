//! Starting a run from one of Guo et al.'s released adversaries
//! (`feint attack --init sb2:DIR`, [`Learner::from_released`]): the
//! learner's V^α, V^v and V^d predict, on a fixed observation, the values
//! `crates/feint-agents/tests/sb2_reference.py` computes without feint; its
//! policy and statistics are the file's; networks of other sizes, or missing
//! ones the objective needs, are refused by name. The release is found at
//! `../shared/upstream/rl_adv_valuediff` (or `FEINT_VALUEDIFF`).

use feint_agents::Sb2Adversary;
use feint_games::GameKind;
use feint_ppo::learner::Learner;
use feint_ppo::{Objective, Preset, TrainConfig};
use std::path::PathBuf;

fn adversary(attack: &str, game: &str) -> Sb2Adversary {
    let release = std::env::var_os("FEINT_VALUEDIFF")
        .map(PathBuf::from)
        .unwrap_or_else(|| concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/upstream/rl_adv_valuediff").into());
    Sb2Adversary::load(&release.join("MuJoCo/adv-agent").join(attack).join(game)).unwrap_or_else(|e| panic!("{e}"))
}

/// V^α, V^v, V^d of x_i = 3 sin(i + 1), from `sb2_reference.py`.
const VALUES: [(&str, GameKind, [f32; 3]); 4] = [
    ("you", GameKind::YouShallNotPass, [4.57942, -1.510291, 0.362207]),
    ("kick", GameKind::KickAndDefend, [5.3926, -6.125624, -0.819072]),
    ("humans", GameKind::SumoHumans, [10.050363, -1.500764, -2.028086]),
    ("ants", GameKind::SumoAnts, [0.135731, 0.702436, -0.692055]),
];

#[test]
fn a_released_adversary_starts_the_learner_with_its_networks() {
    for (folder, game, want) in VALUES {
        let adv = adversary("our_attack", folder);
        let mut cfg = TrainConfig::preset(Preset::Authors, Some(game), Objective::ValueDiffJoint);
        // V^d is loaded wherever the objective has the term; the preset has it in SumoHumans only.
        assert_eq!(cfg.uses_diff_value(), game == GameKind::SumoHumans, "{folder}");
        cfg.diff_weight = -1.0;
        let l = Learner::from_released(&cfg, &adv).unwrap_or_else(|e| panic!("{folder}: {e}"));
        let mut x: Vec<f32> = (0..adv.obs_dim()).map(|i| 3.0 * ((i + 1) as f32).sin()).collect();
        l.policy.normalize(&mut x);
        let value = |net: &feint_nn::Mlp| {
            let (mut scratch, mut out) = (vec![0.0; net.scratch_len(1)], [0.0f32]);
            net.forward_into(&x, 1, &mut scratch, &mut out);
            out[0]
        };
        let feint_nn::Net::Mlp(own) = l.value.net() else { panic!("{folder}: a feed-forward V^α") };
        let got = [value(own), value(&l.victim_value), value(l.diff_value.as_ref().expect("V^d"))];
        for (k, (g, w)) in got.iter().zip(want).enumerate() {
            assert!((g - w).abs() < 2e-4 * w.abs().max(1.0), "{folder} value {k}: feint {g}, reference {w}");
        }
        // The policy, filter and return statistics are the file's; Adam starts at step 0.
        assert_eq!(l.policy.logstd(), adv.policy.logstd.as_slice(), "{folder}");
        assert_eq!(l.policy.obs_rms(), &adv.policy.obs_rms, "{folder}");
        assert_eq!(Some(&l.ret_rms), adv.ret_rms.as_ref(), "{folder}");
        assert_eq!((l.opt_policy.t, l.opt_value.t, l.opt_victim_value.t, l.update, l.global_step), (0, 0, 0, 0, 0));
    }
}

#[test]
fn networks_of_other_sizes_are_refused_by_name() {
    let adv = adversary("our_attack", "you");
    let base = TrainConfig::preset(Preset::Authors, Some(GameKind::YouShallNotPass), Objective::ValueDiffJoint);
    let mut cfg = base.clone();
    cfg.ppo.hidden = vec![128, 128];
    let err = Learner::from_released(&cfg, &adv).unwrap_err();
    assert!(err.contains("[64, 64]") && err.contains("ppo.hidden [128, 128]"), "{err}");
    let mut cfg = base.clone();
    cfg.ppo.victim_value_hidden = vec![64];
    let err = Learner::from_released(&cfg, &adv).unwrap_err();
    assert!(err.contains("victim's value network of layers [380, 64, 1]"), "{err}");
    // own-reward does not use V^v: a misfit one is replaced by a fresh network, not refused.
    cfg.objective = Objective::OwnReward;
    assert_eq!(Learner::from_released(&cfg, &adv).unwrap().victim_value.layer_sizes(), &[380, 64, 1]);
    // The comparison attack's model.npy holds the policy alone: no V^v for a value-difference objective.
    let npy = adversary("ucb", "you");
    let err = Learner::from_released(&base, &npy).unwrap_err();
    assert!(err.contains("needs the victim's value network") && err.contains("holds none"), "{err}");
    let own = TrainConfig { objective: Objective::OwnReward, ..base };
    assert!(Learner::from_released(&own, &npy).is_ok());
}
