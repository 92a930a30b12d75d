//! Generalized advantage estimation (Schulman et al. 2016), as CleanRL
//! computes it over a collection of `steps` × `envs` (step-major): one value
//! function's advantages and returns; [`crate::buffer`] runs it for each of
//! a run's value functions.

/// Fills `adv` and `returns` (= adv + values). `dones[t]` marks that the episode
/// ended *at* step t (its reward was the last); `last_values` bootstraps after
/// the final step for episodes still running.
#[allow(clippy::too_many_arguments)]
pub fn gae(
    rewards: &[f32],
    values: &[f32],
    dones: &[bool],
    last_values: &[f32],
    envs: usize,
    gamma: f32,
    lambda: f32,
    adv: &mut [f32],
    returns: &mut [f32],
) {
    let steps = rewards.len() / envs;
    for (e, &bootstrap) in last_values.iter().enumerate().take(envs) {
        let mut last = 0.0;
        for t in (0..steps).rev() {
            let i = t * envs + e;
            let next_value = if t + 1 == steps { bootstrap } else { values[i + envs] };
            let live = if dones[i] { 0.0 } else { 1.0 };
            let delta = rewards[i] + gamma * next_value * live - values[i];
            last = delta + gamma * lambda * live * last;
            adv[i] = last;
            returns[i] = last + values[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_case() {
        // One env, three steps, the episode ends at t = 1, γ = 0.9, λ = 0.5.
        let rewards = [1.0, 2.0, 3.0];
        let values = [0.5, 1.0, 2.0];
        let dones = [false, true, false];
        let (mut adv, mut returns) = ([0.0; 3], [0.0; 3]);
        gae(&rewards, &values, &dones, &[4.0], 1, 0.9, 0.5, &mut adv, &mut returns);
        // t=2: δ = 3 + 0.9·4 - 2 = 4.6;           A = 4.6
        // t=1: δ = 2 - 1 = 1 (terminal);          A = 1
        // t=0: δ = 1 + 0.9·1 - 0.5 = 1.4;         A = 1.4 + 0.45·1 = 1.85
        let expected = [1.85, 1.0, 4.6];
        for i in 0..3 {
            assert!((adv[i] - expected[i]).abs() < 1e-6, "{adv:?}");
            assert!((returns[i] - expected[i] - values[i]).abs() < 1e-6);
        }
    }

    #[test]
    fn envs_are_independent_and_interleaved() {
        // Two envs, step-major: env 1 has all-zero rewards and values.
        let rewards = [1.0, 0.0, 1.0, 0.0];
        let values = [0.0; 4];
        let dones = [false; 4];
        let (mut adv, mut returns) = ([0.0; 4], [0.0; 4]);
        gae(&rewards, &values, &dones, &[0.0, 0.0], 2, 1.0, 1.0, &mut adv, &mut returns);
        assert_eq!(adv, [2.0, 0.0, 1.0, 0.0]);
    }
}
