//! `y = x W + b` on host buffers for the inference kernels (the linear layers of every MLP of Section IV).
//! Weights are copied from burn's `Linear` (row-major `[d_in, d_out]`); products go through `gemm` on the calling thread.

use std::mem::MaybeUninit;

use burn::nn::Linear;
use burn::tensor::Tensor;

use super::HostError;

/// `y = x W + b` with `W` `[d_in, d_out]` row-major, as burn's `Linear` stores it.
#[derive(Debug, Clone)]
pub struct Dense {
    /// Input features.
    pub d_in: usize,
    /// Output features.
    pub d_out: usize,
    /// `[d_in, d_out]` row-major.
    pub weight: Vec<f32>,
    /// `[d_out]`.
    pub bias: Vec<f32>,
}

impl Dense {
    /// The `Linear`s' weights side by side (columns of the first, then the second, ...);
    /// a missing bias is zeros.
    pub fn side_by_side(linears: &[&Linear]) -> Result<Self, HostError> {
        let host =
            |tensor: Tensor<2>| tensor.into_data().try_to_vec::<f32>().map_err(|e| HostError::Dtype(format!("{e:?}")));
        let [d_in, _] = linears[0].weight.dims();
        let widths: Vec<usize> = linears.iter().map(|linear| linear.weight.dims()[1]).collect();
        let d_out = widths.iter().sum();
        let mut weight = vec![0.0f32; d_in * d_out];
        let mut bias = vec![0.0f32; d_out];
        let mut column = 0;
        for (linear, &width) in linears.iter().zip(&widths) {
            assert_eq!(linear.weight.dims()[0], d_in, "side-by-side layers read the same input");
            let values = host(linear.weight.val())?;
            for row in 0..d_in {
                weight[row * d_out + column..row * d_out + column + width]
                    .copy_from_slice(&values[row * width..(row + 1) * width]);
            }
            if let Some(b) = &linear.bias {
                let values = host(b.val().unsqueeze::<2>())?;
                bias[column..column + width].copy_from_slice(&values);
            }
            column += width;
        }
        Ok(Self { d_in, d_out, weight, bias })
    }

    /// `out = x W + b` for `rows` rows of `x` (`out` is resized).
    pub fn apply(&self, x: &[f32], rows: usize, out: &mut Vec<f32>) {
        self.product(x, rows, out);
        add_bias(out, &self.bias, false);
    }

    /// `out = x W` without the bias, for kernels that add it in a later pass over the
    /// same values (`out` is resized).
    pub fn product(&self, x: &[f32], rows: usize, out: &mut Vec<f32>) {
        assert_eq!(x.len(), rows * self.d_in, "input of {} values for [{rows}, {}]", x.len(), self.d_in);
        let len = rows * self.d_out;
        out.clear();
        out.reserve(len);
        matmul_into(x, &self.weight, &mut out.spare_capacity_mut()[..len], rows, self.d_in, self.d_out);
        // SAFETY: `matmul_into` wrote all `len` elements of the spare capacity.
        unsafe { out.set_len(len) };
    }
}

/// `out += a b` (`accumulate`) or `out = a b` for row-major `a` `[m, k]`, `b` `[k, n]`,
/// `out` `[m, n]`, on this thread.
///
/// # Panics
/// If a slice's length does not match its shape.
pub fn matmul(a: &[f32], b: &[f32], out: &mut [f32], m: usize, k: usize, n: usize, accumulate: bool) {
    assert_eq!(a.len(), m * k, "lhs of {} values for [{m}, {k}]", a.len());
    assert_eq!(b.len(), k * n, "rhs of {} values for [{k}, {n}]", b.len());
    assert_eq!(out.len(), m * n, "output of {} values for [{m}, {n}]", out.len());
    if k == 0 && !accumulate {
        out.fill(0.0);
    }
    if m == 0 || n == 0 || k == 0 {
        return;
    }
    let (k_i, n_i) = (k as isize, n as isize);
    // SAFETY: the three slices hold exactly [m, k], [k, n] and [m, n] row-major
    // elements (checked above), so every index gemm forms from these strides is in
    // bounds; `out` is borrowed mutably and does not alias `a` or `b`.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            out.as_mut_ptr(),
            1,
            n_i,
            accumulate,
            a.as_ptr(),
            1,
            k_i,
            b.as_ptr(),
            1,
            n_i,
            1.0f32,
            1.0f32,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// `out = a b` into uninitialised memory (no zero-fill first) for row-major `a`
/// `[m, k]`, `b` `[k, n]`, `out` `[m, n]`, on this thread; every element is written.
///
/// # Panics
/// If a slice's length does not match its shape.
pub fn matmul_into(a: &[f32], b: &[f32], out: &mut [MaybeUninit<f32>], m: usize, k: usize, n: usize) {
    assert_eq!(a.len(), m * k, "lhs of {} values for [{m}, {k}]", a.len());
    assert_eq!(b.len(), k * n, "rhs of {} values for [{k}, {n}]", b.len());
    assert_eq!(out.len(), m * n, "output of {} values for [{m}, {n}]", out.len());
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        out.fill(MaybeUninit::new(0.0));
        return;
    }
    let (k_i, n_i) = (k as isize, n as isize);
    // SAFETY: as in `matmul`; with `read_dst = false` gemm only writes `out` (dst :=
    // lhs rhs, every element), so no uninitialised value is read, and `MaybeUninit<f32>`
    // has the layout of `f32`.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            out.as_mut_ptr().cast::<f32>(),
            1,
            n_i,
            false,
            a.as_ptr(),
            1,
            k_i,
            b.as_ptr(),
            1,
            n_i,
            0.0f32,
            1.0f32,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// Adds `bias` to every row of `x` (`[rows, bias.len()]`), then applies a ReLU when `relu`.
pub fn add_bias(x: &mut [f32], bias: &[f32], relu: bool) {
    for row in x.chunks_exact_mut(bias.len()) {
        match relu {
            true => row.iter_mut().zip(bias).for_each(|(v, b)| *v = (*v + b).max(0.0)),
            false => row.iter_mut().zip(bias).for_each(|(v, b)| *v += b),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matmul_adds_or_writes_the_product() {
        let a = [1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0]; // [2, 3]
        let b = [1.0f32, 0.0, 0.0, 1.0, 1.0, 1.0]; // [3, 2]
        let mut out = vec![10.0f32, 20.0, 30.0, 40.0];
        matmul(&a, &b, &mut out, 2, 3, 2, true);
        assert_eq!(out, [14.0, 25.0, 40.0, 51.0]);
        matmul(&a, &b, &mut out, 2, 3, 2, false);
        assert_eq!(out, [4.0, 5.0, 10.0, 11.0]);
        let dense = Dense { d_in: 3, d_out: 2, weight: b.to_vec(), bias: vec![0.5, -0.5] };
        let mut written = vec![7.0f32; 1]; // reused scratch of another size
        dense.product(&a, 2, &mut written);
        assert_eq!(written, [4.0, 5.0, 10.0, 11.0]);
        dense.apply(&a, 2, &mut written);
        assert_eq!(written, [4.5, 4.5, 10.5, 10.5]);
    }
}
