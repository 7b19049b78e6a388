//! [`Mlp`]: a dense feed-forward network with a flat parameter vector, batched forward passes and
//! hand-written derivatives: reverse mode (vector–Jacobian products, for gradients) and forward
//! mode (Jacobian–vector products, for Fisher-vector products).
//!
//! Parameters are laid out as PyTorch's `model.parameters()` lists them, which is also mjrl's
//! flat vector: for each layer, input first, `weight` (`n_out × n_in`, row-major) then `bias`.
//! Batches are row-major `n × width` slices. Every loop runs in a fixed order, so the same inputs
//! give bit-identical results on every run.

use serde::{Deserialize, Serialize};

use crate::rng_streams::uniform_sym;

/// The nonlinearity after every layer but the last (the last is linear).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// `tanh` (mjrl's policy network).
    Tanh,
    /// `max(0, x)` (mjrl's MLP value baseline).
    Relu,
}

impl Activation {
    fn apply(self, v: &mut [f64]) {
        match self {
            Activation::Tanh => v.iter_mut().for_each(|x| *x = x.tanh()),
            Activation::Relu => v.iter_mut().for_each(|x| *x = x.max(0.0)),
        }
    }

    /// Multiplies `d` by the derivative, written in terms of the activation's output `h`.
    fn backprop(self, h: &[f64], d: &mut [f64]) {
        match self {
            Activation::Tanh => d.iter_mut().zip(h).for_each(|(d, h)| *d *= 1.0 - h * h),
            Activation::Relu => d.iter_mut().zip(h).for_each(|(d, h)| {
                if *h <= 0.0 {
                    *d = 0.0;
                }
            }),
        }
    }
}

/// A dense network: `sizes[0]` inputs, `sizes[last]` linear outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    sizes: Vec<usize>,
    activation: Activation,
    /// The flat parameter vector (see the module docs for the layout).
    pub params: Vec<f64>,
}

/// The activations of one batch: `layers[0]` is the input, `layers[l]` the output of layer l
/// (after its nonlinearity; the last is the linear output).
#[derive(Debug, Clone)]
pub struct Forward {
    /// Rows in the batch.
    pub n: usize,
    /// Per layer, row-major `n × sizes[l]`.
    pub layers: Vec<Vec<f64>>,
}

impl Forward {
    /// The network output, row-major `n × n_out`.
    pub fn output(&self) -> &[f64] {
        self.layers.last().map(Vec::as_slice).unwrap_or(&[])
    }
}

/// `y += a · x` over the common length. Plain index loops: the compiler vectorises them in
/// release builds, and they stay tolerable in unoptimised test builds.
#[inline]
pub fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    let n = x.len().min(y.len());
    let (x, y) = (&x[..n], &mut y[..n]);
    for i in 0..n {
        y[i] += a * x[i];
    }
}

/// A dot product with four independent accumulators (vectorisable, fixed order).
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0; 4];
    let body = n - n % 4;
    let mut i = 0;
    while i < body {
        acc[0] += a[i] * b[i];
        acc[1] += a[i + 1] * b[i + 1];
        acc[2] += a[i + 2] * b[i + 2];
        acc[3] += a[i + 3] * b[i + 3];
        i += 4;
    }
    let mut tail = 0.0;
    for k in body..n {
        tail += a[k] * b[k];
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// A strided matrix view: element (i, j) is `data[i·rs + j·cs]`.
#[derive(Clone, Copy)]
struct View<'a> {
    data: &'a [f64],
    rs: usize,
    cs: usize,
}

impl<'a> View<'a> {
    /// Row-major `rows × cols`.
    fn rows(data: &'a [f64], cols: usize) -> Self {
        View { data, rs: cols, cs: 1 }
    }

    /// The transpose of a row-major matrix with `cols` columns.
    fn transposed(data: &'a [f64], cols: usize) -> Self {
        View { data, rs: 1, cs: cols }
    }

    fn fits(&self, rows: usize, cols: usize) -> bool {
        rows == 0 || cols == 0 || (rows - 1) * self.rs + (cols - 1) * self.cs < self.data.len()
    }
}

/// `C (m × n, row-major) = β·C + A (m × k) · B (k × n)` through `matrixmultiply::dgemm`
/// (single-threaded, fixed blocking: the same inputs give the same bits).
fn gemm(m: usize, k: usize, n: usize, a: View<'_>, b: View<'_>, beta: f64, c: &mut [f64]) {
    assert!(a.fits(m, k) && b.fits(k, n) && c.len() >= m * n, "gemm operands smaller than {m}×{k}·{k}×{n}");
    if m == 0 || n == 0 {
        return;
    }
    // SAFETY: the assertion above keeps every index (i·rs + j·cs) the kernel touches inside the
    // slices; `c` is borrowed mutably and does not alias `a` or `b`.
    unsafe {
        matrixmultiply::dgemm(
            m,
            k,
            n,
            1.0,
            a.data.as_ptr(),
            a.rs as isize,
            a.cs as isize,
            b.data.as_ptr(),
            b.rs as isize,
            b.cs as isize,
            beta,
            c.as_mut_ptr(),
            n as isize,
            1,
        );
    }
}

/// Adds `bias` to every row of `y`.
fn add_rows(y: &mut [f64], bias: &[f64]) {
    for row in y.chunks_exact_mut(bias.len()) {
        axpy(1.0, bias, row);
    }
}

impl Mlp {
    /// A network with PyTorch's default `nn.Linear` initialisation (weights and biases
    /// ~ U(−1/√fan_in, 1/√fan_in)), drawing weights then biases, layer by layer, from `rng`.
    pub fn new_torch_default(sizes: &[usize], activation: Activation, rng: &mut sim::Rng) -> Self {
        let mut params = Vec::with_capacity(Self::count(sizes));
        for w in sizes.windows(2) {
            let (n_in, n_out) = (w[0], w[1]);
            let bound = 1.0 / (n_in as f64).sqrt();
            params.extend((0..n_in * n_out).map(|_| uniform_sym(rng, bound)));
            params.extend((0..n_out).map(|_| uniform_sym(rng, bound)));
        }
        Mlp { sizes: sizes.to_vec(), activation, params }
    }

    /// A network with the given parameters; `None` if the vector has the wrong length.
    pub fn from_params(sizes: &[usize], activation: Activation, params: Vec<f64>) -> Option<Self> {
        (params.len() == Self::count(sizes) && sizes.len() >= 2).then(|| Mlp {
            sizes: sizes.to_vec(),
            activation,
            params,
        })
    }

    /// Parameters of a network with these layer widths.
    pub fn count(sizes: &[usize]) -> usize {
        sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum()
    }

    /// Layer widths, input first.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// The hidden nonlinearity.
    pub fn activation(&self) -> Activation {
        self.activation
    }

    /// Inputs.
    pub fn n_in(&self) -> usize {
        self.sizes[0]
    }

    /// Outputs.
    pub fn n_out(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// Number of dense layers.
    pub fn n_layers(&self) -> usize {
        self.sizes.len() - 1
    }

    /// Offset of layer `l`'s weight in the flat vector (its bias follows it).
    pub fn layer_offset(&self, l: usize) -> usize {
        Self::count(&self.sizes[..=l])
    }

    /// Layer `l`'s (weight, bias) within a vector of this network's layout.
    pub fn split<'a>(&self, v: &'a [f64], l: usize) -> (&'a [f64], &'a [f64]) {
        let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
        let o = self.layer_offset(l);
        (&v[o..o + n_in * n_out], &v[o + n_in * n_out..o + n_in * n_out + n_out])
    }

    fn split_mut<'a>(&self, v: &'a mut [f64], l: usize) -> (&'a mut [f64], &'a mut [f64]) {
        let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
        let o = self.layer_offset(l);
        let (w, b) = v[o..o + n_in * n_out + n_out].split_at_mut(n_in * n_out);
        (w, b)
    }

    /// Runs a batch of `x.len() / n_in` rows, keeping every layer's activations.
    pub fn forward(&self, x: &[f64]) -> Forward {
        let n = x.len() / self.n_in();
        let mut layers = Vec::with_capacity(self.sizes.len());
        layers.push(x[..n * self.n_in()].to_vec());
        for l in 0..self.n_layers() {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let (w, b) = self.split(&self.params, l);
            let mut y = vec![0.0; n * n_out];
            gemm(n, n_in, n_out, View::rows(&layers[l], n_in), View::transposed(w, n_in), 0.0, &mut y);
            add_rows(&mut y, b);
            if l + 1 < self.n_layers() {
                self.activation.apply(&mut y);
            }
            layers.push(y);
        }
        Forward { n, layers }
    }

    /// Reverse mode: adds `Σ_rows (∂out/∂θ)ᵀ · d_out[row]` to `grad` (this network's layout).
    pub fn backward(&self, fwd: &Forward, d_out: &[f64], grad: &mut [f64]) {
        let mut delta = d_out[..fwd.n * self.n_out()].to_vec();
        for l in (0..self.n_layers()).rev() {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let h = &fwd.layers[l];
            let (gw, gb) = self.split_mut(grad, l);
            gemm(n_out, fwd.n, n_in, View::transposed(&delta, n_out), View::rows(h, n_in), 1.0, gw);
            for dr in delta.chunks_exact(n_out) {
                axpy(1.0, dr, gb);
            }
            if l > 0 {
                let (w, _) = self.split(&self.params, l);
                let mut dh = vec![0.0; fwd.n * n_in];
                gemm(fwd.n, n_out, n_in, View::rows(&delta, n_out), View::rows(w, n_in), 0.0, &mut dh);
                self.activation.backprop(h, &mut dh);
                delta = dh;
            }
        }
    }

    /// Forward mode: the output direction `(∂out/∂θ) · v` for every row (`n × n_out`).
    pub fn jvp(&self, fwd: &Forward, v: &[f64]) -> Vec<f64> {
        let n = fwd.n;
        let mut dh: Option<Vec<f64>> = None; // d(input) = 0
        for l in 0..self.n_layers() {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let (w, _) = self.split(&self.params, l);
            let (vw, vb) = self.split(v, l);
            let mut dz = vec![0.0; n * n_out];
            gemm(n, n_in, n_out, View::rows(&fwd.layers[l], n_in), View::transposed(vw, n_in), 0.0, &mut dz);
            if let Some(dh) = &dh {
                gemm(n, n_in, n_out, View::rows(dh, n_in), View::transposed(w, n_in), 1.0, &mut dz);
            }
            add_rows(&mut dz, vb);
            if l + 1 < self.n_layers() {
                self.activation.backprop(&fwd.layers[l + 1], &mut dz);
            }
            dh = Some(dz);
        }
        dh.unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn net(act: Activation) -> Mlp {
        Mlp::new_torch_default(&[5, 7, 6, 3], act, &mut sim::Rng::seed_from(4))
    }

    fn inputs(n: usize, width: usize) -> Vec<f64> {
        let mut r = sim::Rng::seed_from(9);
        (0..n * width).map(|_| r.normal()).collect()
    }

    #[test]
    fn torch_default_init_respects_fan_in_bounds() {
        let m = net(Activation::Tanh);
        assert_eq!(m.params.len(), 5 * 7 + 7 + 7 * 6 + 6 + 6 * 3 + 3);
        let (w0, b0) = m.split(&m.params, 0);
        let bound = 1.0 / 5f64.sqrt();
        assert!(w0.iter().chain(b0).all(|v| v.abs() <= bound));
        assert!(w0.iter().any(|v| v.abs() > 0.5 * bound));
        let (w2, _) = m.split(&m.params, 2);
        assert!(w2.iter().all(|v| v.abs() <= 1.0 / 6f64.sqrt()));
    }

    #[test]
    fn forward_matches_a_scalar_evaluation() {
        let m = net(Activation::Tanh);
        let x = inputs(2, 5);
        let out = m.forward(&x);
        let row = &x[5..10];
        let mut h = row.to_vec();
        for l in 0..3 {
            let (w, b) = m.split(&m.params, l);
            let n_out = b.len();
            let mut y: Vec<f64> = (0..n_out).map(|o| b[o] + dot(&w[o * h.len()..(o + 1) * h.len()], &h)).collect();
            if l < 2 {
                y.iter_mut().for_each(|v| *v = v.tanh());
            }
            h = y;
        }
        for (a, b) in out.output()[3..6].iter().zip(&h) {
            assert!((a - b).abs() < 1e-14, "{a} vs {b}");
        }
    }

    /// Reverse and forward mode against central differences of `Σ c · out`.
    #[test]
    fn backward_and_jvp_match_finite_differences() {
        for act in [Activation::Tanh, Activation::Relu] {
            let m = net(act);
            let x = inputs(4, 5);
            let c = inputs(4, 3);
            let f = |p: &[f64]| {
                let mm = Mlp::from_params(m.sizes(), act, p.to_vec()).unwrap();
                dot(mm.forward(&x).output(), &c)
            };
            let fwd = m.forward(&x);
            let mut g = vec![0.0; m.params.len()];
            m.backward(&fwd, &c, &mut g);
            let eps = 1e-6;
            for i in 0..m.params.len() {
                let mut p = m.params.clone();
                p[i] += eps;
                let up = f(&p);
                p[i] -= 2.0 * eps;
                let fd = (up - f(&p)) / (2.0 * eps);
                assert!((fd - g[i]).abs() < 1e-6 * (1.0 + fd.abs()), "{act:?} param {i}: {fd} vs {}", g[i]);
            }
            // J·v, contracted with c, equals gᵀv.
            let v = inputs(1, m.params.len());
            let jv = m.jvp(&fwd, &v);
            let lhs = dot(&jv, &c);
            let rhs = dot(&g, &v);
            assert!((lhs - rhs).abs() < 1e-10 * (1.0 + rhs.abs()), "{lhs} vs {rhs}");
        }
    }
}
