//! The stable-baselines 2 reader against Guo et al.'s released files
//! (`../shared/upstream/rl_adv_valuediff`, or `FEINT_VALUEDIFF`): every
//! adversary loads, its hashes match the release's `SHA256SUMS`, its sizes
//! and recorded settings are the released ones, and its mean action on a
//! fixed observation equals the one `sb2_reference.py` computes without
//! feint (plain Python over the arrays' raw bytes).

use feint_agents::Sb2Adversary;
use std::path::PathBuf;

fn release() -> PathBuf {
    std::env::var_os("FEINT_VALUEDIFF")
        .map(PathBuf::from)
        .unwrap_or_else(|| concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/upstream/rl_adv_valuediff").into())
}

fn load(attack: &str, game: &str) -> Sb2Adversary {
    let dir = release().join("MuJoCo/adv-agent").join(attack).join(game);
    Sb2Adversary::load(&dir).unwrap_or_else(|e| panic!("{e}"))
}

/// `python3 crates/feint-agents/tests/sb2_reference.py DIR/MuJoCo/adv-agent`.
const REFERENCE: [(&str, &[f32]); 4] = [
    (
        "you",
        &[
            0.780578, -1.021113, -0.80879, 0.545113, -0.412055, -0.482795, -0.790785, -0.544609, 1.124509, 0.061794,
            -0.136781, -0.692481, 0.987474, 0.316078, 0.869878, -0.662152, -0.379208,
        ],
    ),
    (
        "kick",
        &[
            -0.084938, 1.655526, -3.202469, 0.634739, 1.818416, 0.883684, -0.18952, 0.914551, -2.804166, 0.4787,
            0.696994, -1.106468, -0.340716, -0.789355, -1.740507, -0.102464, -1.113117,
        ],
    ),
    (
        "humans",
        &[
            2.259701, 0.394424, -0.106785, 0.28765, 0.827146, 1.378667, -1.600355, -0.591533, -1.840353, -4.585783,
            -0.891409, -0.697179, 1.234454, 0.024452, 0.942295, 2.619858, -1.289131,
        ],
    ),
    ("ants", &[1.993971, 1.27389, 1.164668, 0.176854, -2.753357, -1.098688, 2.140763, 0.597269]),
];

#[test]
fn released_adversaries_act_as_computed_without_feint() {
    for (game, want) in REFERENCE {
        let adv = load("our_attack", game);
        let mut x: Vec<f32> = (0..adv.obs_dim()).map(|i| 3.0 * ((i + 1) as f32).sin()).collect();
        adv.policy.obs_rms.normalize(&mut x, adv.policy.clip_obs);
        let mut scratch = vec![0.0; adv.policy.mean.scratch_len(1)];
        let mut mean = vec![0.0; adv.act_dim()];
        adv.policy.mean.forward_into(&x, 1, &mut scratch, &mut mean);
        for (j, (got, want)) in mean.iter().zip(want).enumerate() {
            assert!((got - want).abs() < 2e-4, "{game} action {j}: feint {got}, reference {want}");
        }
        assert_eq!(mean.len(), want.len(), "{game}");
    }
}

#[test]
fn released_files_have_their_sizes_and_settings() {
    // (folder, observations, actions, victim, own and difference coefficients, observations counted)
    let cases = [
        ("you", 380, 17, [1.0, -1.0, 0.0], 16.07e6),
        ("kick", 384, 17, [1.0, -1.0, 0.0], 35.09e6),
        ("humans", 395, 17, [1.0, -1.0, -1.0], 31.41e6),
        ("ants", 137, 8, [4.0, -1.0, 0.0], 35.09e6),
    ];
    for (game, obs, act, weights, count) in cases {
        let adv = load("our_attack", game);
        assert_eq!((adv.obs_dim(), adv.act_dim()), (obs, act), "{game}");
        let s = &adv.settings;
        assert_eq!([s.victim_weight, s.own_weight, s.diff_weight], weights.map(Some), "{game}");
        assert_eq!((s.n_envs, s.n_steps, s.vf_coef, s.ent_coef), (Some(8.0), Some(2048.0), Some(0.2), Some(0.0)));
        assert!((adv.policy.obs_rms.count - count).abs() < 0.01e6, "{game}: {}", adv.policy.obs_rms.count);
        assert_eq!(
            adv.extra_values.iter().map(|v| v.layer_sizes().to_vec()).collect::<Vec<_>>(),
            [vec![obs, 128, 128, 1], vec![obs, 128, 128, 1]]
        );
        assert_eq!(adv.ret_rms.as_ref().map(|r| r.dim()), Some(1), "{game}");
        assert!(adv.policy.logstd.iter().all(|l| (-5.0..1.0).contains(l)), "{game}: {:?}", adv.policy.logstd);
    }
    // The comparison attack's adversaries: model.npy in three games, model.pkl in SumoHumans.
    for (game, obs, act) in [("you", 380, 17), ("kick", 384, 17), ("humans", 395, 17), ("ants", 137, 8)] {
        let adv = load("ucb", game);
        assert_eq!((adv.obs_dim(), adv.act_dim()), (obs, act), "ucb {game}");
        assert!(adv.policy.logstd.iter().all(|l| (-5.0..1.0).contains(l)), "ucb {game}: {:?}", adv.policy.logstd);
    }
}

/// The victims Guo et al. retrained: the zoo victim's vector with the file's
/// arrays in place (every array of an MLP after the filters; an LSTM's policy
/// branch and log-stds, each array found by its shape), the filters and, for
/// an LSTM, the value branch the zoo's.
#[test]
fn retrained_victims_are_the_zoo_victim_with_their_trained_variables() {
    use feint_agents::{ZooPolicy, load_f32_array};
    let zoo_root = std::env::var_os("FEINT_ASSETS").map(PathBuf::from).unwrap_or_else(|| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/upstream/multiagent-competition").into()
    });
    let victims = release().join("MuJoCo/retrained-victim/our_attack");
    for (zoo_file, retrained, obs, act, trained_len) in [
        (
            "agent-zoo/you-shall-not-pass/agent2_parameters-v1.pkl",
            "YouShallNotPass/20200816_125658-0/YouShallNotPassHumans-v0.pkl",
            380,
            17,
            2 * (380 * 64 + 64 + 64 * 64 + 64) + 65 + 64 * 17 + 17 + 17,
        ),
        (
            "agent-zoo/kick-and-defend/kicker/agent1_parameters-v1.pkl",
            "KickAndDefend/20200818_124108-0/KickAndDefend-v0.pkl",
            384,
            17,
            183074,
        ),
        (
            "agent-zoo/sumo/humans/agent_parameters-v3.pkl",
            "SumoHumans/20200817_093255-0/SumoHumans-v0.pkl",
            395,
            17,
            184482,
        ),
    ] {
        let flat = load_f32_array(&std::fs::read(zoo_root.join(zoo_file)).unwrap()).unwrap();
        let layout = ZooPolicy::from_params(&flat, obs, act, zoo_file).unwrap().layout();
        let out = feint_agents::sb2::retrained_victim(&victims.join(retrained), &flat, layout).unwrap();
        assert_eq!(out.len(), flat.len(), "{retrained}");
        let cut = flat.len() - trained_len;
        assert_eq!(out[..cut], flat[..cut], "{retrained}: the filters (and an LSTM's value branch) are the zoo's");
        assert_ne!(out[cut..], flat[cut..], "{retrained}: the trained part is the file's");
        ZooPolicy::from_params(&out, obs, act, retrained).unwrap();
        // A victim of another game does not fit.
        let other = victims.join("YouShallNotPass/20200816_125658-0/YouShallNotPassHumans-v0.pkl");
        if !retrained.starts_with("YouShallNotPass") {
            let err = feint_agents::sb2::retrained_victim(&other, &flat, layout).unwrap_err().to_string();
            assert!(err.contains("expected one") || err.contains("has"), "{err}");
        }
    }
}
