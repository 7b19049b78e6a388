//! [`Adam`]: PyTorch's `torch.optim.Adam` (β = (0.9, 0.999), ε = 1e-8, no AMSGrad), including its
//! `weight_decay` (an L2 term `wd·θ` added to the gradient before the moments). The state is
//! serialisable so a resumed run continues the same optimiser.

use serde::{Deserialize, Serialize};

/// Adam with its moment estimates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Adam {
    /// Learning rate.
    pub learning_rate: f64,
    /// L2 coefficient added to the gradient.
    pub weight_decay: f64,
    /// First-moment decay.
    pub beta1: f64,
    /// Second-moment decay.
    pub beta2: f64,
    /// Denominator guard.
    pub eps: f64,
    /// Steps taken.
    pub steps: u64,
    /// First moments.
    pub m: Vec<f64>,
    /// Second moments.
    pub v: Vec<f64>,
}

impl Adam {
    /// A fresh optimiser for `n` parameters.
    pub fn new(n: usize, learning_rate: f64, weight_decay: f64) -> Self {
        Adam {
            learning_rate,
            weight_decay,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            steps: 0,
            m: vec![0.0; n],
            v: vec![0.0; n],
        }
    }

    /// One update of `params` with gradient `grad` (as `optimizer.step()` after `backward()`).
    pub fn step(&mut self, params: &mut [f64], grad: &[f64]) {
        self.steps += 1;
        let t = self.steps as i32;
        let bc1 = 1.0 - self.beta1.powi(t);
        let bc2_sqrt = (1.0 - self.beta2.powi(t)).sqrt();
        let step_size = self.learning_rate / bc1;
        for (((p, g), m), v) in params.iter_mut().zip(grad).zip(&mut self.m).zip(&mut self.v) {
            let g = g + self.weight_decay * *p;
            *m = self.beta1 * *m + (1.0 - self.beta1) * g;
            *v = self.beta2 * *v + (1.0 - self.beta2) * g * g;
            *p -= step_size * *m / (v.sqrt() / bc2_sqrt + self.eps);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_step_moves_each_parameter_by_the_learning_rate() {
        // With bias correction, step 1 is lr · g/|g| (up to ε).
        let mut a = Adam::new(2, 0.01, 0.0);
        let mut p = [1.0, -2.0];
        a.step(&mut p, &[3.0, -0.5]);
        assert!((p[0] - 0.99).abs() < 1e-9 && (p[1] + 1.99).abs() < 1e-9, "{p:?}");
    }

    #[test]
    fn weight_decay_is_an_l2_gradient_term() {
        // grad 0, wd 0.1, θ = 2: the effective gradient is 0.2 > 0, so θ decreases by lr.
        let mut a = Adam::new(1, 0.05, 0.1);
        let mut p = [2.0];
        a.step(&mut p, &[0.0]);
        assert!((p[0] - 1.95).abs() < 1e-7, "{}", p[0]);
        // Two steps with the same gradient match the closed form.
        let mut b = Adam::new(1, 1e-3, 0.0);
        let mut q = [0.0];
        b.step(&mut q, &[1.0]);
        b.step(&mut q, &[1.0]);
        assert!((q[0] + 2e-3).abs() < 1e-9, "{}", q[0]);
    }

    #[test]
    fn minimises_a_quadratic() {
        let mut a = Adam::new(1, 0.1, 0.0);
        let mut p = [5.0];
        for _ in 0..500 {
            let g = [2.0 * (p[0] - 1.5)];
            a.step(&mut p, &g);
        }
        assert!((p[0] - 1.5).abs() < 1e-2, "{}", p[0]);
    }
}
