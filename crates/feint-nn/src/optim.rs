//! Optimization over flat float32 parameter vectors: the [`Adam`] optimizer
//! with `torch.optim.Adam`'s update, bias correction and rounding steps, and
//! [`clip_grad_norm`], which rescales several gradient slices by their
//! global L2 norm as `torch.nn.utils.clip_grad_norm_` does. Adam acts on
//! each element alone, so parameters kept in several vectors (a network's
//! and a separate log-std, say) can each have their own `Adam` with the same
//! learning rate and step exactly as one optimizer over all of them would.

/// Adam (Kingma & Ba) as `torch.optim.Adam` without weight decay or AMSGrad.
///
/// Hyperparameters are float64, as PyTorch's Python floats are, and may be
/// changed between steps (for a decaying learning rate). The state `m`, `v`
/// and `t` is public for checkpointing: restoring it, with the same
/// hyperparameters, continues the run exactly.
#[derive(Debug, Clone, PartialEq)]
pub struct Adam {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    /// First-moment estimate, one per parameter.
    pub m: Vec<f32>,
    /// Second-moment estimate, one per parameter.
    pub v: Vec<f32>,
    /// Steps taken so far.
    pub t: u64,
}

impl Adam {
    /// A fresh optimizer for `num_params` parameters with PyTorch's default
    /// betas (0.9, 0.999); PPO uses `eps = 1e-5` where PyTorch's default is
    /// 1e-8.
    pub fn new(num_params: usize, lr: f64, eps: f64) -> Self {
        Self { lr, beta1: 0.9, beta2: 0.999, eps, m: vec![0.0; num_params], v: vec![0.0; num_params], t: 0 }
    }

    /// One update of `params` by their gradient `grads`: with `t` the new
    /// step count, `m ← β₁m + (1-β₁)g`, `v ← β₂v + (1-β₂)g²` and
    /// `p ← p - lr·m̂/(√v̂ + eps)` where `m̂ = m/(1-β₁ᵗ)` and
    /// `v̂ = v/(1-β₂ᵗ)`, each computed in the order PyTorch's single-tensor
    /// implementation rounds it.
    ///
    /// # Panics
    /// If `params`, `grads`, `m` and `v` differ in length.
    pub fn step(&mut self, params: &mut [f32], grads: &[f32]) {
        let n = self.m.len();
        assert!(
            params.len() == n && grads.len() == n && self.v.len() == n,
            "Adam::step: {} params and {} grads for a state of {n} (m) and {} (v)",
            params.len(),
            grads.len(),
            self.v.len()
        );
        self.t += 1;
        let t = self.t as f64;
        let bias_correction1 = 1.0 - self.beta1.powf(t);
        let bias_correction2 = 1.0 - self.beta2.powf(t);
        let step_size = (self.lr / bias_correction1) as f32;
        let bias_correction2_sqrt = bias_correction2.sqrt() as f32;
        let (w1, beta2, w2, eps) =
            ((1.0 - self.beta1) as f32, self.beta2 as f32, (1.0 - self.beta2) as f32, self.eps as f32);
        for (((p, &g), m), v) in params.iter_mut().zip(grads).zip(&mut self.m).zip(&mut self.v) {
            // exp_avg.lerp_(grad, 1 - beta1)
            *m += w1 * (g - *m);
            // exp_avg_sq.mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
            *v = *v * beta2 + w2 * g * g;
            // param.addcdiv_(exp_avg, denom, value=-step_size)
            let denom = v.sqrt() / bias_correction2_sqrt + eps;
            *p -= step_size * *m / denom;
        }
    }
}

/// Scales the gradient slices `grads` together so that their global L2 norm
/// (over all elements of all slices) is at most `max_norm`, and returns the
/// norm before scaling. As `torch.nn.utils.clip_grad_norm_`, the factor is
/// `max_norm / (norm + 1e-6)`, applied only where it is below one; a NaN
/// norm leaves the gradients as they are. The sum of squares is taken in
/// float64.
pub fn clip_grad_norm(grads: &mut [&mut [f32]], max_norm: f32) -> f32 {
    let sum_sq: f64 = grads.iter().flat_map(|g| g.iter()).map(|&g| f64::from(g) * f64::from(g)).sum();
    let norm = sum_sq.sqrt() as f32;
    let scale = max_norm / (norm + 1e-6);
    if scale < 1.0 {
        for g in grads.iter_mut().flat_map(|g| g.iter_mut()) {
            *g *= scale;
        }
    }
    norm
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adam_matches_two_hand_computed_steps() {
        // lr 0.01, eps 1e-5, gradients (0.5, -2, 0) then (-0.25, 1, 0).
        // Step 1: m = 0.1g, v = 0.001g², m̂ = g, v̂ = g², so each parameter
        // moves by lr·g/(|g| + eps): 0.01·0.5/0.50001 and 0.01·2/2.00001.
        // Step 2, first parameter: m = 0.045 - 0.025 = 0.02,
        // v = 0.00024975 + 0.0000625 = 0.00031225, m̂ = 0.02/0.19,
        // v̂ = 0.00031225/0.001999, update 0.01·m̂/(√v̂ + 1e-5)
        // = 0.002663303…; second parameter: m = -0.08, v = 0.004996,
        // m̂ = -0.08/0.19, v̂ = 0.004996/0.001999, update -0.002663354….
        let mut adam = Adam::new(3, 0.01, 1e-5);
        let mut p = [1.0f32, -1.0, 0.5];
        adam.step(&mut p, &[0.5, -2.0, 0.0]);
        let after_one = [1.0 - 0.01 * 0.5 / 0.50001, -1.0 + 0.01 * 2.0 / 2.00001, 0.5];
        adam.step(&mut p, &[-0.25, 1.0, 0.0]);
        let update = |m: f64, v: f64| 0.01 * (m / 0.19) / ((v / 0.001999f64).sqrt() + 1e-5);
        let want = [after_one[0] - update(0.02, 0.00031225), after_one[1] - update(-0.08, 0.004996), 0.5];
        assert!((update(0.02, 0.00031225) - 0.002_663_303).abs() < 1e-9);
        assert!((update(-0.08, 0.004996) + 0.002_663_354).abs() < 1e-9);
        for (got, want) in p.iter().zip(want) {
            assert!((f64::from(*got) - want).abs() < 2e-7, "got {got}, want {want}");
        }
        assert_eq!(adam.t, 2);
        assert_eq!(adam.m[2..], [0.0]);
        assert!((f64::from(adam.m[0]) - 0.02).abs() < 1e-8 && (f64::from(adam.v[1]) - 0.004996).abs() < 1e-9);
    }

    #[test]
    fn adam_restored_from_its_state_continues_the_same_run() {
        let grads = [[0.3f32, -0.7], [0.1, 0.2], [-0.5, 0.05]];
        let mut adam = Adam::new(2, 3e-4, 1e-5);
        let mut p = [0.2f32, 0.4];
        adam.step(&mut p, &grads[0]);
        let mut restored = Adam { m: adam.m.clone(), v: adam.v.clone(), t: adam.t, ..Adam::new(2, 3e-4, 1e-5) };
        let mut q = p;
        for (lr, g) in [(2e-4, &grads[1]), (1e-4, &grads[2])] {
            (adam.lr, restored.lr) = (lr, lr);
            adam.step(&mut p, g);
            restored.step(&mut q, g);
        }
        assert_eq!((p, &adam), (q, &restored));
    }

    #[test]
    #[should_panic(expected = "3 params and 2 grads")]
    fn adam_checks_lengths() {
        Adam::new(3, 0.1, 1e-8).step(&mut [0.0; 3], &[0.0; 2]);
    }

    #[test]
    fn clip_grad_norm_scales_all_slices_by_the_global_norm() {
        let (mut a, mut b) = ([3.0f32, 0.0], [4.0f32]);
        // The global norm is 5 although neither slice alone exceeds 4.
        let norm = clip_grad_norm(&mut [&mut a, &mut b], 1.0);
        assert_eq!(norm, 5.0);
        let scale = 1.0 / (5.0 + 1e-6);
        assert_eq!((a, b), ([3.0 * scale, 0.0], [4.0 * scale]));
        let clipped = a.iter().chain(&b).map(|g| g * g).sum::<f32>().sqrt();
        assert!((clipped - 1.0).abs() < 1e-6);
        // Below the threshold nothing changes.
        let (mut a, mut b) = ([0.3f32, -0.4], [0.0f32; 3]);
        assert!((clip_grad_norm(&mut [&mut a, &mut b], 0.6) - 0.5).abs() < 1e-7);
        assert_eq!((a, b), ([0.3, -0.4], [0.0; 3]));
        assert_eq!(clip_grad_norm(&mut [], 1.0), 0.0);
    }
}
